"""`lab study`'s map as a Rerun recording: its figures, its table, and each heat map as a tensor
whose values show on hover.

    /figures/map, /figures/dqn             the PNG figures (`lab.report.study`)
    /table                                 the region's size and the axes (markdown)
    /map/<skills>/<policy>/<rule>/<name>   a matrix [dv, tau] of the cells' `name`, a tab of
                                           the viewer per name
"""

from __future__ import annotations

import uuid
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from lab.record.sinks import APP_ID


def record_map(
    path: Path,
    maps: dict[str, tuple[np.ndarray, tuple[float, float] | None]],
    figures: dict[str, Path],
    table: str,
) -> None:
    """Write the recording `path`: `maps` (entity path below /map: a matrix [dv, tau] and its
    colour range, None for the viewer's own) with dv growing upwards as in the figures,
    `figures` (name: PNG) below /figures, and `table` (markdown) at /table, all static."""
    stream = rr.RecordingStream(f"{APP_ID}-study", recording_id=f"study-{uuid.uuid4().hex[:12]}")
    views = [rrb.Spatial2DView(origin=f"/figures/{name}", name=name) for name in figures]
    quantities = dict.fromkeys(name.rsplit("/", 1)[1] for name in maps)
    grids = [
        rrb.Grid(
            *(
                rrb.TensorView(origin=f"/map/{name}", name=name.rsplit("/", 1)[0])
                for name in maps
                if name.endswith(f"/{quantity}")
            ),
            name=quantity,
        )
        for quantity in quantities
    ]
    text = rrb.TextDocumentView(origin="/table", name="table")
    layout = rrb.Tabs(*views, text, *grids)
    stream.save(path, default_blueprint=rrb.Blueprint(layout, collapse_panels=True))
    for name, png in figures.items():
        stream.log(f"/figures/{name}", rr.EncodedImage(path=png), static=True)
    stream.log("/table", rr.TextDocument(table, media_type=rr.MediaType.MARKDOWN), static=True)
    for name, (matrix, colours) in maps.items():
        tensor = rr.Tensor(matrix[::-1], dim_names=("dv", "tau"), value_range=colours)
        stream.log(f"/map/{name}", tensor, static=True)
    stream.flush()
    stream.disconnect()
