"""What the page of `lab gui` offers to download, through the browser (never a path on the
server): the oracle's mu as CSV, the value maps as PNG, the bandit run's iterations as CSV and
its bandit's state as JSON (which the Context panel uploads back). Each is `(file name, bytes)`,
made from the session as it is; a ValueError says why there is nothing to download yet."""

from __future__ import annotations

import io
import json
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image

from lab.gui.pictures import maps_picture

if TYPE_CHECKING:
    from lab.gui.session import Session

KINDS = {
    "curve": "mu(w) (CSV)",
    "maps": "value maps (PNG)",
    "run": "the run's w_t, R_t (CSV)",
    "state": "the bandit's state (JSON)",
}
"""Each download, by its request's name, and its button's words."""


def csv_text(header: list[str], rows: np.ndarray) -> bytes:
    """A CSV file: `header`, then a line per row of numbers (each written exactly: repr)."""
    lines = [",".join(header)]
    lines += [",".join(repr(float(v)) for v in row) for row in np.atleast_2d(rows)]
    return ("\n".join(lines) + "\n").encode()


def curve_file(session: Session) -> tuple[str, bytes]:
    """mu at each weight vector of the truth's grid, with its standard error."""
    if session.mu is None:
        raise ValueError(f"no truth yet: {session.loading_text()}")
    names = [f"w_{name}" for name in session.source.names]
    rows = np.column_stack([session.truth.weights, session.mu, session.mu_se])
    return f"mu-{session.preset}.csv", csv_text([*names, "mu", "standard_error"], rows)


def maps_file(session: Session) -> tuple[str, bytes]:
    """The value maps as the Watch panel shows them."""
    out = io.BytesIO()
    Image.fromarray(maps_picture(session)).save(out, format="png")
    return f"value-maps-{'-'.join(map(str, session.layout))}.png", out.getvalue()


def run_file(session: Session) -> tuple[str, bytes]:
    """The bandit run's iterations: t, each skill's w_t, R_t."""
    run = session.run
    if run is None or not run.view.t:
        raise ValueError("no run's iterations to download: start one in Bandit mode")
    view = run.view
    t = np.arange(1, view.t + 1)
    names = [f"w_{name}" for name in session.source.names]
    rows = np.column_stack([t, view.weights, view.rewards])
    return f"{run.spec.name}.csv", csv_text(["t", *names, "R"], rows)


def state_file(session: Session) -> tuple[str, bytes]:
    """The last bandit run's `state_dict()` as JSON (the Context panel uploads it back)."""
    run = session.run
    if run is None:
        raise ValueError("no bandit run's state to download: start one in Bandit mode")
    with run.lock:
        state = run.bandit.state_dict()
    return f"{run.spec.name}-t{state['t']}.json", json.dumps(state).encode()


MAKERS = {"curve": curve_file, "maps": maps_file, "run": run_file, "state": state_file}
