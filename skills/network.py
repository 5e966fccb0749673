"""The Q-network: a CNN aligned to the game's cell grid, from uint8 RGB frames to Q-values.

The first convolution has kernel = stride = the cell size, so each of its outputs sees exactly
one cell (after cropping the frame's margin); a 3 x 3 convolution relates neighbouring cells, and
two linear layers read the whole board. Inputs are zero-centred (x / 255 - 0.5): with x / 255
alone the network barely tells an agent on its goal from an agent on another object. The
centring is folded into the first convolution (weights W / 255, bias b - 0.5 * sum W), which is
the same function of the same parameters and saves two passes over every frame; the frame stays
channels-last, which the convolution reads directly.

Training reads frames through `from_tiles`: when a frame's board is a tiling by a few distinct
tiles (the collect game's 15), the first convolution, which sees one cell at a time, needs to run
once per tile, not once per cell, and its ReLU once per tile too; the 3 x 3 convolution is then
a sum, over a cell's 9 neighbour positions, of what the tile there adds from that position (a
table of 9 x 15 rows, `embedding_bag`); the linear layers are the same. It is the same function
of the same parameters, up to float rounding (the tests check it against `forward` on the drawn
frames), so its gradients are those of the pixel network, at a fraction of the cost.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import torch
from torch import nn

MAX_SIZE = 4096
"""The largest frame side, margin, cell, channel count, width or action count."""
MAX_PARAMETERS = 10**8
"""The most parameters an architecture may have (400 MB of float32)."""
SHAPES = (
    ("frame", 3, 1),
    ("margin", 0, 0),
    ("cell", 0, 1),
    ("channels", 2, 1),
    ("hidden", 0, 1),
    ("actions", 0, 1),
)
"""Each field's name, how many numbers it holds (0: one, not a tuple) and its least value."""


@dataclass(frozen=True)
class Architecture:
    """The shape of a `CellQNetwork`; stored with every skill."""

    frame: tuple[int, int, int] = (84, 84, 3)
    """input frame height, width, channels (uint8)"""
    margin: int = 2
    """pixels cropped from every side before the cell grid starts"""
    cell: int = 8
    """pixels per cell, the first convolution's kernel and stride"""
    channels: tuple[int, int] = (16, 32)
    """output channels of the cell convolution and of the 3 x 3 convolution ((16, 16) trained
    1.7x faster, but its purple-circle skill looped on 1 of 1,000 unseen layouts)"""
    hidden: int = 128
    """width of the hidden linear layer"""
    actions: int = 5
    """number of actions, the output width"""

    def __post_init__(self) -> None:
        for name, count, low in SHAPES:
            value = getattr(self, name)
            numbers = value if count else (value,)
            if (count and not (isinstance(value, tuple) and len(value) == count)) or not all(
                isinstance(n, int) and not isinstance(n, bool) and low <= n <= MAX_SIZE
                for n in numbers
            ):
                what = f"{count} whole numbers" if count else "a whole number"
                raise ValueError(
                    f"architecture {name} must be {what} in {low}..{MAX_SIZE}, got {value!r}"
                )
        rows, cols = self.grid
        if rows < 1 or cols < 1:
            raise ValueError(f"architecture {self} leaves no whole cell in a {self.frame} frame")
        if self.parameters > MAX_PARAMETERS:
            raise ValueError(
                f"architecture {self} has {self.parameters} parameters, more than {MAX_PARAMETERS}"
            )

    def to_dict(self) -> dict:
        return {"name": "CellQNetwork", **asdict(self)}

    @classmethod
    def from_dict(cls, d: object) -> Architecture:
        """The architecture `to_dict` wrote (lists for tuples); ValueError for anything else."""
        if not isinstance(d, dict):
            raise ValueError(f"an architecture must be an object, got {d!r}")
        d = dict(d)
        if d.pop("name", None) != "CellQNetwork":
            raise ValueError(f"unknown architecture {d!r}; this version knows CellQNetwork")
        known = [f.name for f in fields(cls)]
        unknown, missing = sorted(set(d) - set(known)), [k for k in known if k not in d]
        if unknown or missing:
            said = [f"unknown keys {', '.join(unknown)}"] if unknown else []
            said += [f"no {', '.join(missing)}"] if missing else []
            raise ValueError(
                f"architecture has {' and '.join(said)}: CellQNetwork takes {', '.join(known)}"
            )
        return cls(**{key: tuple(v) if isinstance(v, list) else v for key, v in d.items()})

    @property
    def parameters(self) -> int:
        """The number of parameters of the network."""
        rows, cols = self.grid
        first, second = self.channels
        cells = (self.frame[2] * self.cell**2 + 1) * first
        board = (first * 9 + 1) * second
        linear = (second * rows * cols + 1) * self.hidden + (self.hidden + 1) * self.actions
        return cells + board + linear

    @property
    def grid(self) -> tuple[int, int]:
        height, width, _ = self.frame
        return (height - 2 * self.margin) // self.cell, (width - 2 * self.margin) // self.cell


class CellQNetwork(nn.Module):
    """Q-values [B, actions] from frames uint8 [B, H, W, C]."""

    def __init__(self, architecture: Architecture = Architecture()) -> None:
        super().__init__()
        self.architecture = a = architecture
        rows, cols = a.grid
        self.cells = nn.Conv2d(a.frame[2], a.channels[0], kernel_size=a.cell, stride=a.cell)
        self.board = nn.Sequential(
            nn.ReLU(),
            nn.Conv2d(a.channels[0], a.channels[1], kernel_size=3, padding=1),
            nn.ReLU(),
            nn.Flatten(),
            nn.Linear(a.channels[1] * rows * cols, a.hidden),
            nn.ReLU(),
            nn.Linear(a.hidden, a.actions),
        )

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        a = self.architecture
        rows, cols = a.grid
        crop = frames[:, a.margin : a.margin + rows * a.cell, a.margin : a.margin + cols * a.cell]
        return self.board(self._cells(crop))

    def from_tiles(self, maps: torch.Tensor, tiles: torch.Tensor) -> torch.Tensor:
        """Q-values [B, actions] of the frames whose boards show `tiles` (uint8 [K, cell, cell,
        C]) as `maps` (int [B, rows, cols], indices into `tiles`) says: `forward` of them."""
        a = self.architecture
        tile_shape = (a.cell, a.cell, a.frame[2])
        if tuple(tiles.shape[1:]) != tile_shape or tuple(maps.shape[1:]) != a.grid:
            raise ValueError(
                f"tiles {tuple(tiles.shape)} and maps {tuple(maps.shape)} do not fit {a}: tiles "
                f"[K, {a.cell}, {a.cell}, {a.frame[2]}] and maps [B, {a.grid[0]}, {a.grid[1]}]"
            )
        per_tile = self._cells(tiles)[:, :, 0, 0].relu()  # [K, channels[0]]
        conv = self.board[1]
        # What a tile adds to a cell's 3 x 3 convolution from each neighbour position [9, K, out];
        # a position off the board (the convolution's zero padding) adds nothing.
        added = torch.einsum("kc,ocij->ijko", per_tile, conv.weight).reshape(9, len(tiles), -1)
        width = added.shape[2]
        added = torch.cat([added, added.new_zeros(9, 1, width)], dim=1).reshape(-1, width)
        x = NeighbourSum.apply(added, self._neighbours(maps, len(tiles)))
        x = (x + conv.bias).view(len(maps), -1, width).transpose(1, 2)
        return self.board[2:](x)

    @staticmethod
    def _neighbours(maps: torch.Tensor, n_tiles: int) -> torch.Tensor:
        """For each cell of maps [B, rows, cols], the rows of the `added` table its 3 x 3
        neighbourhood picks [B * rows * cols, 9]: position p's tile t is row p * (K + 1) + t,
        and a position off the board is tile K."""
        rows, cols = maps.shape[1:]
        padded = nn.functional.pad(maps, (1, 1, 1, 1), value=n_tiles)
        around = [padded[:, i : i + rows, j : j + cols] for i in range(3) for j in range(3)]
        offsets = torch.arange(9) * (n_tiles + 1)
        return (torch.stack(around, dim=-1) + offsets).reshape(-1, 9)

    def _cells(self, pixels: torch.Tensor) -> torch.Tensor:
        """The first convolution of uint8 pixels [B, H, W, C], their centring folded into it."""
        weight = self.cells.weight / 255.0
        bias = self.cells.bias - 0.5 * self.cells.weight.sum(dim=(1, 2, 3))
        x = pixels.float().permute(0, 3, 1, 2)
        return nn.functional.conv2d(x, weight, bias, stride=self.architecture.cell)


class NeighbourSum(torch.autograd.Function):
    """out[n] = sum over j of table[rows[n, j]]: a bag sum whose gradient is added up row by row
    (`index_add_`, one pass per neighbour position) instead of sorted as `embedding_bag`'s is,
    which took 8 ms of a 20 ms update."""

    @staticmethod
    def forward(ctx, table: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
        ctx.save_for_backward(rows)
        ctx.table_shape = table.shape
        return nn.functional.embedding_bag(rows, table, mode="sum")

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> tuple[torch.Tensor, None]:
        (rows,) = ctx.saved_tensors
        table = grad.new_zeros(ctx.table_shape)
        for position in range(rows.shape[1]):
            table.index_add_(0, rows[:, position], grad)
        return table, None
