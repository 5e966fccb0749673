"""The rules and the picture of the "collect objects" game, shared by the single and batched envs.

The board is 10 x 10 cells, row-major (cell = 10 * row + col), walled on its border and at six
interior cells, which leaves 58 free cells. Six objects, one of each colour x shape, lie on free
cells with the agent. Actions: 0 north, 1 east, 2 south, 3 west (a move into a wall leaves the
agent in place), 4 pickup. Picking up any object ends the episode: every object is absorbing,
which is what makes the weighted composition of Eq. 9 exact (see `lab.oracle`).

A layout is the compact state of a game: an int array of 7 board cells, the agent's first, then
the objects' in the order of `OBJECTS`. `Games` plays N games and draws their frames in numpy
from precomputed 8 x 8 pixel tiles, one per cell, inside a 2-pixel wall-coloured margin;
`tile_maps` says which tile each cell shows (training reads frames through it, see
`skills.CellQNetwork.from_tiles`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

SIZE = 10
INTERIOR_WALLS = ((3, 5), (4, 4), (4, 5), (5, 3), (5, 4), (6, 4))
OBJECTS = (
    "purple_circle",
    "purple_square",
    "beige_circle",
    "beige_square",
    "blue_circle",
    "blue_square",
)
N_OBJECTS = len(OBJECTS)
N_ACTIONS = 5
NORTH, EAST, SOUTH, WEST, PICKUP = range(N_ACTIONS)
ACTION_NAMES = ("north", "east", "south", "west", "pickup")

STEP_REWARD = -0.1
GOAL_REWARD = 1.0
OTHER_REWARD = -1.0


def _walls() -> np.ndarray:
    wall = np.zeros((SIZE, SIZE), dtype=bool)
    wall[0, :] = wall[-1, :] = wall[:, 0] = wall[:, -1] = True
    for row, col in INTERIOR_WALLS:
        wall[row, col] = True
    return wall


WALL = _walls()
"""`WALL[row, col]` is True on a wall cell."""
FREE_CELLS = np.flatnonzero(~WALL.ravel())
"""The 58 free board cells, ascending."""
N_FREE = len(FREE_CELLS)
FREE_INDEX = np.full(SIZE * SIZE, -1, dtype=np.int64)
"""`FREE_INDEX[cell]` is the cell's position in `FREE_CELLS`, -1 for a wall."""
FREE_INDEX[FREE_CELLS] = np.arange(N_FREE)


def _next_cell() -> np.ndarray:
    moves = ((-1, 0), (0, 1), (1, 0), (0, -1), (0, 0))
    table = np.tile(np.arange(SIZE * SIZE)[:, None], (1, N_ACTIONS))
    for cell in FREE_CELLS:
        row, col = divmod(int(cell), SIZE)
        for action, (dr, dc) in enumerate(moves):
            if not WALL[row + dr, col + dc]:
                table[cell, action] = (row + dr) * SIZE + col + dc
    return table


NEXT_CELL = _next_cell()
"""`NEXT_CELL[cell, action]`: where the agent stands after the action (pickup stays)."""


def parse_task(task: str) -> tuple[str, ...]:
    """The goal objects of a task named like "purple_circle" or "purple_circle|beige_square"."""
    names = tuple(name.strip() for name in task.split("|")) if isinstance(task, str) else ()
    unknown = [name for name in names if name not in OBJECTS]
    if not names or unknown or len(set(names)) != len(names):
        raise ValueError(
            f"unknown task {task!r}: a task is one or more distinct objects joined by '|', "
            f"each one of {', '.join(OBJECTS)}"
        )
    return tuple(name for name in OBJECTS if name in names)


def check_tasks(names: tuple[str, ...]) -> tuple[str, ...]:
    """The skills to compose: two or more distinct single-object tasks, in the order given;
    ValueError otherwise."""
    unknown = [name for name in names if name not in OBJECTS]
    if len(names) < 2 or unknown or len(set(names)) != len(names):
        named = ", ".join(name or repr(name) for name in unknown)  # an empty name shows as ''
        said = f"unknown {named}" if unknown else f"got {', '.join(names) or 'none'}"
        raise ValueError(
            f"--tasks must name two or more distinct skills, each one of {', '.join(OBJECTS)} "
            f"({said})"
        )
    return tuple(names)


def task_rewards(task: str) -> np.ndarray:
    """Per-object pickup rewards of a base task: +1 for a goal object, -1 for any other."""
    goals = parse_task(task)
    return np.array([GOAL_REWARD if name in goals else OTHER_REWARD for name in OBJECTS])


def episode_returns(
    values: np.ndarray, collected: np.ndarray, steps: np.ndarray, step_cost: float | np.ndarray
) -> np.ndarray:
    """Returns under per-episode object values [E, 6] and step costs (one, or [E]) of episodes
    that collected object `collected` [E] (-1: none) after `steps` [E] steps."""
    values = np.broadcast_to(values, (len(collected), N_OBJECTS))
    cost = np.broadcast_to(np.asarray(step_cost, dtype=np.float64), (len(collected),))
    picked = collected >= 0
    returns = -cost * steps.astype(np.float64)
    returns[picked] += cost[picked] + values[picked, collected[picked]]
    return returns


def random_layout(rng: np.random.Generator) -> np.ndarray:
    """A layout with the agent and six objects on 7 distinct uniformly drawn free cells."""
    return FREE_CELLS[rng.choice(N_FREE, size=1 + N_OBJECTS, replace=False)]


def random_layouts(rng: np.random.Generator, n: int) -> np.ndarray:
    """`n` random layouts [n, 7], drawn one after another from `rng`."""
    return np.stack([random_layout(rng) for _ in range(n)])


def check_layout(layout: Sequence | np.ndarray) -> np.ndarray:
    """A layout given as 7 board cells or 7 (row, col) pairs, validated, as an int64 array.

    The objects need distinct free cells; the agent may stand on an object, as it does mid-game.
    """
    array = np.asarray(layout)
    if array.shape == (1 + N_OBJECTS, 2) and np.issubdtype(array.dtype, np.integer):
        if array.min() < 0 or array.max() >= SIZE:
            raise ValueError(
                f"layout {array.tolist()}: a (row, col) pair needs row and col in 0..{SIZE - 1}"
            )
        array = array[:, 0] * SIZE + array[:, 1]
    if array.shape != (1 + N_OBJECTS,) or not np.issubdtype(array.dtype, np.integer):
        raise ValueError(
            f"a layout is 7 cells (agent, then {', '.join(OBJECTS)}) as board indices "
            f"row * 10 + col or (row, col) pairs; got {layout!r}"
        )
    array = array.astype(np.int64)
    if array.min() < 0 or array.max() >= SIZE * SIZE or (FREE_INDEX[array] < 0).any():
        raise ValueError(f"layout {array.tolist()} puts something on a wall or off the board")
    if len(set(array[1:].tolist())) != N_OBJECTS:
        raise ValueError(f"layout {array.tolist()} puts two objects on one cell")
    return array


# The picture: flat colours near the original game's.
GROUND = (101, 159, 62)
WALL_COLOUR = (151, 113, 74)
AGENT_COLOUR = (20, 20, 20)
COLOURS = {"purple": (163, 73, 164), "beige": (224, 209, 175), "blue": (30, 167, 225)}
TILE = 8
MARGIN = 2
FRAME_SHAPE = (MARGIN * 2 + SIZE * TILE, MARGIN * 2 + SIZE * TILE, 3)


def _shape_mask(shape: str) -> np.ndarray:
    mask = np.zeros((TILE, TILE), dtype=bool)
    mask[1:7, 1:7] = True
    if shape == "circle":
        for row, col in ((1, 1), (1, 6), (6, 1), (6, 6)):
            mask[row, col] = False
    return mask


def _agent_mask() -> np.ndarray:
    mask = np.zeros((TILE, TILE), dtype=bool)
    mask[3:5, 2:6] = mask[2:6, 3:5] = True
    return mask


def _tiles() -> np.ndarray:
    """Tiles 0..5: object i on the ground; 6: ground; 7..12: the agent on object i; 13: agent."""
    tiles = np.empty((2 * N_OBJECTS + 2, TILE, TILE, 3), dtype=np.uint8)
    tiles[:] = GROUND
    for i, name in enumerate(OBJECTS):
        colour, shape = name.split("_")
        tiles[i][_shape_mask(shape)] = COLOURS[colour]
        tiles[N_OBJECTS + 1 + i] = tiles[i]
    tiles[N_OBJECTS + 1 :][:, _agent_mask()] = AGENT_COLOUR
    return tiles


TILES = _tiles()
# The tile of a cell holding object k, without and with the agent; k = -1 (no object) picks the
# last entry: the bare ground, the agent alone.
BARE_TILES = np.arange(N_OBJECTS + 1)
AGENT_TILES = np.arange(N_OBJECTS + 1, 2 * N_OBJECTS + 2)


def _background() -> np.ndarray:
    frame = np.empty(FRAME_SHAPE, dtype=np.uint8)
    frame[:] = WALL_COLOUR
    board = frame[MARGIN:-MARGIN, MARGIN:-MARGIN].reshape(SIZE, TILE, SIZE, TILE, 3)
    board.transpose(0, 2, 1, 3, 4)[~WALL] = GROUND
    return frame


BACKGROUND = _background()


class Games:
    """N games: their layouts, which object lies on each cell, and their frames.

    `place` starts games on given layouts and paints their whole frames; `step` applies one
    action in each of some games and repaints only the two cells an agent left and entered. Both
    paint the same pixels, so a frame depends on its layout alone. The single and the batched env
    both play through this class, which is what makes them agree bit for bit.
    """

    def __init__(self, n: int) -> None:
        self.layouts = np.zeros((n, 1 + N_OBJECTS), dtype=np.int64)
        self.frames = np.empty((n, *FRAME_SHAPE), dtype=np.uint8)
        # object_at[game, cell]: the index of the object on the cell, -1 for none.
        self._object_at = np.full((n, SIZE * SIZE), -1, dtype=np.int64)
        # A view of the board area as [game, row, y, col, x, rgb], for tile writes.
        self._cells = self.frames[:, MARGIN:-MARGIN, MARGIN:-MARGIN].reshape(
            n, SIZE, TILE, SIZE, TILE, 3, copy=False
        )

    def place(self, games: np.ndarray, layouts: np.ndarray) -> None:
        """Put `games` (indices) on `layouts` [len(games), 7] and paint their frames."""
        self.layouts[games] = layouts
        self._object_at[games] = -1
        self._object_at[games[:, None], layouts[:, 1:]] = np.arange(N_OBJECTS)
        self.frames[games] = BACKGROUND
        for i in range(N_OBJECTS):
            self._paint(games, layouts[:, 1 + i], np.full(len(games), i))
        self._paint(games, layouts[:, 0], AGENT_TILES[self._object_at[games, layouts[:, 0]]])

    def step(
        self, games: np.ndarray, actions: np.ndarray, object_rewards: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One action in each of `games`; returns (rewards, terminated, collected).

        `collected` is the index of the object picked up, -1 where none was.
        """
        agents = self.layouts[games, 0]
        under = self._object_at[games, agents]
        collected = np.where(actions == PICKUP, under, -1)
        terminated = collected >= 0
        rewards = np.where(terminated, object_rewards[collected], STEP_REWARD)
        moved = NEXT_CELL[agents, actions]
        self.layouts[games, 0] = moved
        self._paint(games, agents, BARE_TILES[under])
        self._paint(games, moved, AGENT_TILES[self._object_at[games, moved]])
        return rewards, terminated, collected

    def _paint(self, games: np.ndarray, cells: np.ndarray, tiles: np.ndarray) -> None:
        rows, cols = np.divmod(cells, SIZE)
        self._cells[games, rows, :, cols] = TILES[tiles]


BOARD_TILES = np.concatenate([TILES, np.full((1, TILE, TILE, 3), WALL_COLOUR, dtype=np.uint8)])
"""Every tile a board cell can show: `TILES`, then a wall cell's (index 14)."""
_BARE_BOARD = np.where(WALL.ravel(), len(TILES), BARE_TILES[-1])


def tile_maps(layouts: np.ndarray) -> np.ndarray:
    """Which of `BOARD_TILES` each cell of layouts [L, 7] shows, int64 [L, 10, 10]: a frame's
    board (inside its margin) is exactly `BOARD_TILES[tile_maps(layouts)]` laid out cell by cell."""
    layouts = np.asarray(layouts, dtype=np.int64).reshape(-1, 1 + N_OBJECTS)
    games = np.arange(len(layouts))
    maps = np.tile(_BARE_BOARD, (len(layouts), 1))
    maps[games[:, None], layouts[:, 1:]] = np.arange(N_OBJECTS)
    agents = layouts[:, 0]
    under = maps[games, agents]
    maps[games, agents] = AGENT_TILES[np.where(under < N_OBJECTS, under, -1)]
    return maps.reshape(-1, SIZE, SIZE)


def draw_layouts(layouts: np.ndarray) -> np.ndarray:
    """The frames [L, 84, 84, 3] of layouts [L, 7], as the envs would show them."""
    layouts = np.asarray(layouts, dtype=np.int64).reshape(-1, 1 + N_OBJECTS)
    games = Games(len(layouts))
    games.place(np.arange(len(layouts)), layouts)
    return games.frames
