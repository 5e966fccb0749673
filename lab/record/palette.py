"""The one palette of the lab's value pictures: blue for low, yellow for high.

Value maps in recordings, the GUI's maps and 3-D floor, and HOO's tree (shaded by mean) all
colour a level in [0, 1] with `shade`; `value_map_image` draws a layout's per-cell values.
"""

from __future__ import annotations

import numpy as np

from lab.env.game import FREE_CELLS, SIZE, WALL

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
