"""The one palette of the lab's value pictures: blue for low, yellow for high; and each skill's
colour in plots, its object's.

Value maps in recordings, the GUI's maps and 3-D floor, and HOO's tree (shaded by mean) all
colour a level in [0, 1] with `shade`; `value_map_image` draws a layout's per-cell values.
`skill_colours` gives each skill's series (its weight, its estimates) the colour its object has on
the board.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lab.env.game import COLOURS, FREE_CELLS, OBJECTS, SIZE, WALL

LOW = np.array([0, 40, 255])
HIGH = np.array([255, 200, 0])
MAP_SCALE = 8
"""Each cell of a value map is drawn as MAP_SCALE x MAP_SCALE pixels."""


def shade(level: np.ndarray) -> np.ndarray:
    """RGB uint8 [..., 3] of levels in [0, 1] (clipped): blue low, yellow high."""
    level = np.clip(level, 0.0, 1.0)[..., None]
    return (LOW * (1 - level) + HIGH * level).astype(np.uint8)


def value_map_image(values: np.ndarray, low: float, high: float) -> np.ndarray:
    """An RGB image of per-free-cell values [58] between `low` and `high`; walls black."""
    level = np.zeros(SIZE * SIZE)
    level[FREE_CELLS] = (values - low) / max(high - low, 1e-9)
    rgb = shade(level)
    rgb[WALL.ravel()] = 0
    image = rgb.reshape(SIZE, SIZE, 3)
    return image.repeat(MAP_SCALE, axis=0).repeat(MAP_SCALE, axis=1)


SQUARE_SHADE = 0.7
"""A square's series is its colour darkened by this factor where the circle of its colour is
composed too (purple circle and purple square), so that the two stay apart."""
OTHER_COLOUR = (150, 150, 150)


def skill_colours(tasks: Sequence[str], tint: float = 0.0) -> dict[str, tuple[int, int, int]]:
    """RGB of each single-object skill's series: its object's board colour (a square's darker
    where its colour's circle is among `tasks`), mixed with white by `tint` in [0, 1]; grey for
    a name that is no object."""
    colours = {}
    for task in tasks:
        if task not in OBJECTS:
            base = np.array(OTHER_COLOUR, dtype=float)
        else:
            colour, shape = task.split("_")
            twin = shape == "square" and f"{colour}_circle" in tasks
            base = np.array(COLOURS[colour], dtype=float) * (SQUARE_SHADE if twin else 1.0)
        colours[task] = tuple(int(v) for v in np.rint(base + tint * (255 - base)))
    return colours
