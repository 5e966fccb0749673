"""What the page draws from the session's numbers: the value maps side by side, HOO's tree and
the arms' selection counts over two skills' w (RGB arrays, `*_picture`), the board in the 3-D
scene (`Board`), the axes of two skills' mu(w) plot (`curve_scales`), and each skill's stroke
in a plot of weights (`skill_stroke`); the mu(w) plot's series, data and axes (`CURVE_SERIES`,
`curve_data`, `curve_axes`).
Values are coloured with the lab's one palette (`lab.record.palette`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import viser

from lab.env.game import AGENT_COLOUR, COLOURS, OBJECTS, SIZE, WALL, WALL_COLOUR
from lab.loop.truth import GRID
from lab.record.palette import MAP_SCALE, shade, value_map_image

if TYPE_CHECKING:
    from lab.gui.session import Session

GAP = 4
"""Pixels between the value maps."""
MAPS_A_ROW = 4
"""Value maps side by side (the composed one, then a skill's each); more go on the next row."""
FLOOR_SCALE = 2
"""The 3-D floor's image is the value map enlarged this many times (sharper in the scene; 4
would cost 8 ms of PNG encoding an update, against 0.8 ms)."""
WALL_HEIGHT = 0.8
"""The 3-D walls' height (a cell is 1 x 1)."""
AGENT_RADIUS = 0.3
"""The 3-D agent's radius: a ball resting on the walls' height, so that no wall hides it."""
AMBIENT, SUN = 2.5, 0.9
"""The 3-D scene's lights: ambient, and from above the camera. Under them (and the client's
tone mapping) the walls' faces show about the game's wall colour, the tops a little lighter."""
CURVE_DEPTH = 0.3
"""The mu(w) plot shows mu from the best's minus this up (the ends of a peaked curve may fall
far below: max-weighted's w = 0 loops, and its curve would be a flat line at this scale)."""


def maps_picture(session: Session) -> np.ndarray:
    """The composed and per-skill value maps max_a Q in rows of `MAPS_A_ROW`, left to right, on
    one colour scale, the agent's cell outlined."""
    maps = [session.composed.max(axis=-1), *session.maps.max(axis=-1)]
    low, high = maps_range(session)
    row, col = divmod(session.agent, SIZE)
    tiles = []
    for values in maps:
        tile = value_map_image(values, low, high)
        cell = tile[
            row * MAP_SCALE : (row + 1) * MAP_SCALE, col * MAP_SCALE : (col + 1) * MAP_SCALE
        ]
        cell[[0, -1], :] = cell[:, [0, -1]] = AGENT_COLOUR
        tiles.append(tile)
    side = tiles[0].shape[0]
    across = min(len(tiles), MAPS_A_ROW)
    blank = np.full((side, side, 3), 255, dtype=np.uint8)
    tiles += [blank] * (-len(tiles) % across)  # the last row filled out with white
    gap = np.full((side, GAP, 3), 255, dtype=np.uint8)
    rows = []
    for start in range(0, len(tiles), across):
        parts = [p for tile in tiles[start : start + across] for p in (tile, gap)][:-1]
        rows += [np.concatenate(parts, axis=1), np.full((GAP, rows_width(across, side), 3), 255)]
    return np.concatenate(rows[:-1], axis=0).astype(np.uint8)


def maps_range(session: Session) -> tuple[float, float]:
    """The value maps' one colour scale: the lowest and highest max_a Q of them all."""
    maps = [session.composed.max(axis=-1), *session.maps.max(axis=-1)]
    return min(float(m.min()) for m in maps), max(float(m.max()) for m in maps)


def colour_bar(width: int = 256, height: int = 8) -> np.ndarray:
    """The value pictures' colour scale as an image: lowest (left, blue) to highest (yellow)."""
    return np.repeat(shade(np.linspace(0.0, 1.0, width))[None], height, axis=0).astype(np.uint8)


def colour_bar_caption(session: Session) -> str:
    """What the value maps' colour bar spans."""
    low, high = maps_range(session)
    return f"colour scale of the maps: max_a Q from {low:.3f} (blue) to {high:.3f} (yellow)"


def rows_width(across: int, side: int) -> int:
    """The width of a row of `across` tiles `side` pixels wide, `GAP` between them."""
    return across * side + (across - 1) * GAP


def maps_caption(names: tuple[str, ...]) -> str:
    """The value maps' label: what each tile is, in order (and how the rows go, if several)."""
    captions = " | ".join(("composed", *names))
    rows = f" (rows of {MAPS_A_ROW}, left to right)" if len(names) + 1 > MAPS_A_ROW else ""
    return f"max_a Q: {captions}{rows}"


def skill_stroke(name: str) -> dict[str, object]:
    """How a skill's weight is drawn in a plot: its object's colour (beige darkened, to show on
    white), solid for a circle, dashed for a square."""
    colour, shape = name.split("_")
    rgb = np.array(COLOURS[colour], dtype=float) * (0.7 if colour == "beige" else 1.0)
    stroke = "#" + "".join(f"{int(c):02x}" for c in rgb)
    return {"stroke": stroke, "width": 1.5, **({"dash": (6.0, 3.0)} if shape == "square" else {})}


def tree_picture(info: dict[str, np.ndarray], width: int = 300) -> np.ndarray:
    """HOO's nodes as bars: the w interval across, depth down, shaded by mean (grey: unplayed)."""
    depth = info["depth"]
    rows = int(depth.max()) + 1
    height = max(3, min(14, 240 // rows))
    image = np.full((rows * height, width, 3), 250, dtype=np.uint8)
    mean = info["mean"]
    played = np.isfinite(mean)
    low, high = (mean[played].min(), mean[played].max()) if played.any() else (0.0, 1.0)
    colours = shade((np.nan_to_num(mean) - low) / max(high - low, 1e-9))
    colours[~played] = 200
    for lo, hi, d, colour in zip(info["lo"][:, 0], info["hi"][:, 0], depth, colours, strict=True):
        x0, x1 = int(lo * width), max(int(lo * width) + 1, int(hi * width) - 1)
        image[d * height : (d + 1) * height - 1, x0:x1] = colour
    return image


def arms_picture(
    w: np.ndarray, counts: np.ndarray, width: int = 300, height: int = 100
) -> np.ndarray:
    """Selection counts as bars at each arm's weight w."""
    image = np.full((height, width, 3), 250, dtype=np.uint8)
    if not len(counts):  # no arm yet (zooming before its first round)
        return image
    tall = (height - 1) * counts / max(int(counts.max()), 1)
    for x, h in zip(np.clip((w * (width - 3)).astype(int), 0, width - 3), tall, strict=True):
        image[height - round(float(h)) :, x : x + 3] = (60, 90, 200)
    return image


class Board:
    """The board in the 3-D scene: walls, the six objects, the agent (a dark ball above the
    walls), in the game's colours; the floor shows the composed values max_a Q_w of each cell
    (blue low, yellow high)."""

    def __init__(self, server: viser.ViserServer) -> None:
        scene = server.scene
        scene.set_up_direction("+z")
        # viser's default lights shine from above and below only: the faces that look at the
        # camera stayed black. Light from all sides instead, and a little from above the camera.
        scene.configure_default_lights(enabled=False)
        scene.configure_environment_map(None)
        scene.add_light_ambient("/lights/ambient", intensity=AMBIENT)
        scene.add_light_directional("/lights/sun", intensity=SUN, position=(0.0, -1.0, 2.0))
        flat = {"cast_shadow": False, "receive_shadow": False}  # shadows cost most in software
        server.initial_camera.position = (0.0, -13.0, 16.0)  # far: software WebGL pays per pixel
        server.initial_camera.look_at = (0.0, 0.0, 0.0)
        for cell in np.flatnonzero(WALL.ravel()):
            x, y = self.xy(int(cell))
            scene.add_box(
                f"/board/walls/{cell}",
                WALL_COLOUR,
                (1.0, 1.0, WALL_HEIGHT),
                position=(x, y, WALL_HEIGHT / 2),
                **flat,
            )
        blank = np.zeros((SIZE * MAP_SCALE, SIZE * MAP_SCALE, 3), dtype=np.uint8)
        self.floor = scene.add_image("/board/floor", blank, SIZE, SIZE, format="png", **flat)
        self.objects = []
        for name in OBJECTS:
            colour, shape = name.split("_")
            if shape == "circle":
                node = scene.add_icosphere(f"/board/{name}", 0.32, COLOURS[colour], **flat)
            else:
                node = scene.add_box(f"/board/{name}", COLOURS[colour], (0.6, 0.6, 0.6), **flat)
            self.objects.append(node)
        self.agent = scene.add_icosphere("/board/agent", AGENT_RADIUS, AGENT_COLOUR, **flat)

    @staticmethod
    def xy(cell: int) -> tuple[float, float]:
        """The scene's (x, y) of a board cell: row 0 at +y, column 0 at -x."""
        row, col = divmod(cell, SIZE)
        return col - (SIZE - 1) / 2, (SIZE - 1) / 2 - row

    def show(self, session: Session, floor: bool) -> None:
        """Objects and agent where the session has them; the floor's values too if `floor`."""
        if floor:
            values = session.composed.max(axis=-1)
            image = value_map_image(values, float(values.min()), float(values.max()))
            # the scene draws an image's first row at -y: flip it, so row 0 lies at +y as above
            self.floor.image = image[::-1].repeat(FLOOR_SCALE, axis=0).repeat(FLOOR_SCALE, axis=1)
        for i, (node, cell) in enumerate(zip(self.objects, session.layout[1:], strict=True)):
            node.position = (*self.xy(int(cell)), 0.32)
            node.visible = not (session.over and session.collected == i)
        self.agent.position = (*self.xy(session.agent), WALL_HEIGHT + AGENT_RADIUS)


def curve_scales(mu: np.ndarray) -> dict[str, viser.uplot.Scale]:
    """The mu(w) plot's axes: w from 0 to 1, and mu from its least, or from `CURVE_DEPTH`
    below its best if it falls further, to just above its best."""
    top, low = float(mu.max()), max(float(mu.min()), float(mu.max()) - CURVE_DEPTH)
    margin = 0.05 * max(top - low, 1e-3)
    y = viser.uplot.Scale(auto=False, range=(low - margin, top + margin))
    return {"x": viser.uplot.Scale(time=False), "y": y}


def curve_note(mu: np.ndarray, best: float) -> str:
    """What the mu(w) plot leaves out ("" if nothing): the values below its floor."""
    if mu.min() >= best - CURVE_DEPTH:
        return ""
    ends = f"mu(0) = {mu[0]:.2f}, mu(1) = {mu[-1]:.2f}"
    return f" · below the plot: mu < {best - CURVE_DEPTH:.2f} ({ends})"


def points(label: str, colour: str, size: float) -> viser.uplot.Series:
    """A series drawn as points only (NaN elsewhere), in `colour`."""
    marks = viser.uplot.Series_Points(show=True, size=size, fill=colour, stroke=colour)
    return viser.uplot.Series(label=label, stroke=colour, width=0, points=marks)


CURVE_SERIES = (
    viser.uplot.Series(label="w"),
    viser.uplot.Series(label="mu(w)", stroke="blue", points=viser.uplot.Series_Points(show=False)),
    viser.uplot.Series(label="w* interval", stroke="orange", width=5),
    points("w*", "red", 11),
    points("your w", "black", 8),
)
"""The mu(w) plot: the curve, the weights within a standard error of the best (w*'s interval)
drawn thick over it, w* and the manual w marked on it."""


def curve_data(session: Session) -> tuple[np.ndarray, ...]:
    """The mu(w) plot's data over `GRID` (NaN while there is no truth): mu, mu on w*'s interval,
    mu at w* and at the manual w (each at the grid's nearest w)."""
    blank = np.full(len(GRID), np.nan)
    mu, best = session.mu, session.best
    if mu is None or best is None:
        return GRID, blank, blank, blank, blank
    interval = np.where((GRID >= best.low - 1e-9) & (GRID <= best.high + 1e-9), mu, np.nan)
    marks = []
    for w in (best.midpoint, session.weights[0]):
        mark = blank.copy()
        k = int(np.abs(GRID - w).argmin())
        mark[k] = mu[k]
        marks.append(mark)
    return GRID, mu, interval, *marks


def curve_axes(session: Session) -> dict[str, viser.uplot.Scale]:
    """The mu(w) plot's axes (`curve_scales`; w alone while there is no truth)."""
    if session.mu is None:
        return {"x": viser.uplot.Scale(time=False)}
    return curve_scales(session.mu)
