"""The Q-network: a CNN aligned to the game's cell grid, from uint8 RGB frames to Q-values.

The first convolution has kernel = stride = the cell size, so each of its outputs sees exactly
one cell (after cropping the frame's margin); a 3 x 3 convolution relates neighbouring cells, and
two linear layers read the whole board. Inputs are zero-centred (x / 255 - 0.5): with x / 255
alone the network barely tells an agent on its goal from an agent on another object. The
centring is folded into the first convolution (weights W / 255, bias b - 0.5 * sum W), which is
the same function of the same parameters and saves two passes over every frame; the frame stays
channels-last, which the convolution reads directly.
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
        x = crop.float().permute(0, 3, 1, 2)
        weight = self.cells.weight / 255.0
        bias = self.cells.bias - 0.5 * self.cells.weight.sum(dim=(1, 2, 3))
        return self.board(nn.functional.conv2d(x, weight, bias, stride=a.cell))
