"""Preferences (`lab.loop.preferences`): preset texts, bad input, the paper presets' values as they
were, and every preset's best weight as docs/presets.md states it.

The numbers of docs/presets.md come from this file's `measure`: run it as a script,

    .venv/bin/python tests/test_preferences.py [--layouts 2000] [--contexts 2000] [--full]

(the oracle's skills at tau = 0.05, `Truth(load_source("oracle"), layouts)`, greedy Eq. 9).
"""

from __future__ import annotations

import argparse
import math
import re

import numpy as np
import pytest

import skills
from lab.env.game import FREE_INDEX, N_OBJECTS, OBJECTS
from lab.loop.preferences import (
    CONTEXT_DIM,
    CONTEXT_HIGH,
    EXAMPLES,
    PRESETS,
    Preference,
    custom_preset,
    number_text,
    preset_for,
    preset_text,
    values_preset,
)
from lab.loop.sources import load_source
from lab.loop.truth import GRID, Truth
from lab.oracle.exact import DISTANCES, greedy_returns

LAYOUTS = 2000
"""The truth's layouts for the documented numbers and the tests."""
CONTEXTS = 2000
"""Contexts per contextual preset: those a run with seed `CONTEXT_SEED` draws, in order."""
CONTEXT_SEED = 0
TIE = 0.001
"""The tie interval of a curve: the weights whose mu is within TIE of the best."""
UNEQUAL_DVS = (0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2)
CONTEXT_FREE = ("paper", *(f"unequal:dv={dv}" for dv in UNEQUAL_DVS))
CONTEXTUAL = (
    "paper-contextual",
    "paper-contextual:d=5",
    "contextual-positive",
    "contextual-positive:d=5",
)
SHOWN = (0, 0.01, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99, 1)
"""The weights docs/presets.md shows each context-free curve at."""

DOCUMENTED_BEST = {  # text: (w*, tie low, tie high), docs/presets.md, 2,000 layouts
    "paper": (0.40, 0.07, 0.93),
    "unequal:dv=0": (0.40, 0.07, 0.93),
    "unequal:dv=0.01": (0.76, 0.14, 0.94),
    "unequal:dv=0.02": (0.76, 0.50, 0.94),
    "unequal:dv=0.05": (0.87, 0.51, 0.96),
    "unequal:dv=0.1": (0.91, 0.68, 0.99),
    "unequal:dv=0.2": (0.99, 0.98, 0.99),
    "unequal:dv=0.5": (1.00, 1.00, 1.00),
    "unequal:dv=1": (1.00, 1.00, 1.00),
    "unequal:dv=2": (1.00, 1.00, 1.00),
}
DOCUMENTED_LAB_BEST = {  # text: the lab's (w*, low, high) within 1 SE, docs/presets.md, 2,000
    "paper": (0.51, 0.24, 0.77),
    "unequal:dv=0.01": (0.79, 0.76, 0.81),
    "unequal:dv=0.02": (0.81, 0.76, 0.86),
    "unequal:dv=0.05": (0.85, 0.80, 0.91),
    "unequal:dv=0.1": (0.93, 0.87, 0.99),
    "unequal:dv=0.2": (0.99, 0.99, 0.99),
    "unequal:dv=1": (1.00, 1.00, 1.00),
}
DOCUMENTED_SHARES = {  # text: shares of w*(x) in [0.2, 0.8] (argmax, lab's), at 0 or 1
    "paper-contextual": (0.0100, 0.0090, 0.8260),
    "paper-contextual:d=5": (0.0075, 0.0105, 0.8430),
    "contextual-positive": (0.6540, 0.6050, 0.0),
    "contextual-positive:d=5": (0.6510, 0.5820, 0.0),
}


# --- the measurements docs/presets.md reports ---------------------------------------------------


def best_of(mu: np.ndarray) -> tuple[float, float, float]:
    """w* (the argmax on GRID) and the tie interval [low, high] of a curve."""
    tied = GRID[mu >= mu.max() - TIE]
    return float(GRID[mu.argmax()]), float(tied.min()), float(tied.max())


def lab_best(truth: Truth, values: np.ndarray, step_cost: float) -> tuple[float, float, float]:
    """The lab's best weight (`Truth.best`): the middle of the weights within one standard
    error of the best, and that interval [low, high]."""
    best = truth.best(values, step_cost)
    return best.midpoint, best.low, best.high


def contexts(preference: Preference, n: int = CONTEXTS) -> list[np.ndarray]:
    """The first n contexts a run with seed CONTEXT_SEED draws (its generator, as `Runs`)."""
    rng = np.random.default_rng([CONTEXT_SEED, 1])
    return [preference.context(rng) for _ in range(n)]


def contextual_summary(truth: Truth, text: str, n: int = CONTEXTS) -> dict[str, float]:
    """How w*(x) is spread over n contexts of a contextual preset."""
    preference = Preference(text, CONTEXT_SEED)
    xs = contexts(preference, n)
    curves = np.stack([truth.curve(preference.values(x), preference.step_cost) for x in xs])
    bests = [best_of(mu) for mu in curves]
    w = np.array([b[0] for b in bests])
    low, high = np.array([b[1] for b in bests]), np.array([b[2] for b in bests])
    fixed = int(curves.mean(axis=0).argmax())
    middles = np.array([lab_best(truth, preference.values(x), preference.step_cost)[0] for x in xs])
    return {
        "interior": float(np.mean((w >= 0.2) & (w <= 0.8))),
        "middle_interior": float(np.mean((middles >= 0.2) & (middles <= 0.8))),
        "edges": float(np.mean((w == 0) | (w == 1))),
        "near_edges": float(np.mean((w <= 0.05) | (w >= 0.95))),
        "tie_inside": float(np.mean((low >= 0.2) & (high <= 0.8))),
        "tie_width": float(np.mean(high - low)),
        "best_fixed_w": float(GRID[fixed]),
        "context_gain": float(np.mean(curves.max(axis=1) - curves[:, fixed])),
        "loss_at_half": float(np.mean(curves.max(axis=1) - curves[:, 50])),
        "histogram": np.histogram(w, bins=[0, 0.005, 0.2, 0.4, 0.6, 0.8, 0.995, 1.0])[0] / n,
    }


def switches(truth: Truth, low: float, high: float) -> tuple[float, dict[int, int]]:
    """The share of layouts where the composed greedy agent collects another goal at weight high
    than at weight low, and, over those, how many moves nearer the purple circle is than the
    beige square (-1: one move nearer): the weights in (low, high) decide only those layouts."""
    chosen = []
    for w in (low, high):
        q = skills.compose(truth.maps, [w, 1.0 - w], truth.tau)
        chosen.append(greedy_returns(q, truth.layouts, np.zeros(N_OBJECTS))[2])
    changed = chosen[0] != chosen[1]
    cells = FREE_INDEX[truth.layouts]
    purple, beige = OBJECTS.index("purple_circle"), OBJECTS.index("beige_square")
    nearer = (
        DISTANCES[cells[:, 0], cells[:, 1 + purple]] - DISTANCES[cells[:, 0], cells[:, 1 + beige]]
    )
    kinds, counts = np.unique(nearer[changed], return_counts=True)
    return float(changed.mean()), dict(zip(kinds.tolist(), counts.tolist(), strict=True))


def measure(layouts: int, n_contexts: int, full: bool) -> None:
    """Print docs/presets.md's tables."""
    truth = Truth(load_source("oracle"), layouts)
    print(f"{layouts} layouts, tau {truth.tau}, greedy Eq. 9; tie: within {TIE} of the best\n")
    print(
        "| preset | w* | tie interval | lab's w* | within 1 SE | mu(w*) ± SE | "
        + " | ".join(f"{w:g}" for w in SHOWN)
        + " |"
    )
    print("|---|---:|---|---:|---|---:|" + "---:|" * len(SHOWN))
    for text in CONTEXT_FREE:
        preference = Preference(text, 0)
        mu = truth.curve(preference.values(), preference.step_cost)
        w, low, high = best_of(mu)
        best = truth.best(preference.values(), preference.step_cost)
        lab = f"{best.midpoint:.2f} | [{best.low:.2f}, {best.high:.2f}]"
        level = f"{mu.max():.4f} ± {best.standard_error:.4f}"
        shown = " | ".join(f"{mu[round(s * 100)]:.4f}" for s in SHOWN)
        print(f"| `{text}` | {w:.2f} | [{low:.2f}, {high:.2f}] | {lab} | {level} | {shown} |")
        if full:
            print("    mu on GRID:", np.array2string(mu, precision=5, max_line_width=200))
    print("\n| weights | layouts whose goal changes | d(purple) - d(beige) in those: count |")
    print("|---|---:|---|")
    for low, high in ((0, 0.01), (0.01, 0.2), (0.2, 0.8), (0.8, 0.99), (0.99, 1)):
        share, kinds = switches(truth, low, high)
        counts = ", ".join(f"{k:+d}: {n}" for k, n in kinds.items())
        print(f"| {low:g} to {high:g} | {share:.4f} | {counts} |")
    print("\nw* of custom:purple_circle=1,beige_square=1-dv (unequal:dv=DV for dv >= 0):\n")
    print("| dv from | w* |")
    print("|---:|---:|")
    last = None
    for dv in np.round(np.arange(-0.6, 0.6005, 0.001), 3):
        p = Preference(f"custom:purple_circle=1,beige_square={number_text(1 - dv)}", 0)
        w = best_of(truth.curve(p.values(), p.step_cost))[0]
        if w != last:
            print(f"| {dv:+.3f} | {w:.2f} |")
            last = w
    print(f"\n{n_contexts} contexts of seed {CONTEXT_SEED}\n")
    print(
        "| preset | w* in [0.2, 0.8] | lab's w* in [0.2, 0.8] | w* = 0 or 1 "
        "| w* <= 0.05 or >= 0.95 | tie inside "
        "[0.2, 0.8] | mean tie width | best fixed w | gain of knowing x | loss at w = 0.5 "
        "| w* in [0,.005) [.005,.2) [.2,.4) [.4,.6) [.6,.8) [.8,.995) [.995,1] |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for text in CONTEXTUAL:
        s = contextual_summary(truth, text, n_contexts)
        histogram = " ".join(f"{h:.3f}" for h in s["histogram"])
        print(
            f"| `{text}` | {s['interior']:.4f} | {s['middle_interior']:.4f} | {s['edges']:.4f} "
            f"| {s['near_edges']:.4f} "
            f"| {s['tie_inside']:.4f} | {s['tie_width']:.2f} | {s['best_fixed_w']:.2f} "
            f"| {s['context_gain']:.4f} | {s['loss_at_half']:.4f} | {histogram} |"
        )


# --- texts -------------------------------------------------------------------------------------

ROUND_TRIPS = {  # a text: its canonical form
    "paper": "paper",
    "paper-contextual": "paper-contextual",
    "paper-contextual:d=100": "paper-contextual",
    "paper-contextual:d=5": "paper-contextual:d=5",
    "paper-contextual: d = 1": "paper-contextual:d=1",
    "unequal:dv=0.05": "unequal:dv=0.05",
    "unequal:dv=0.10": "unequal:dv=0.1",
    "unequal:dv=2.0": "unequal:dv=2",
    "unequal:dv=-0": "unequal:dv=0",
    "unequal:dv=1e-3": "unequal:dv=0.001",
    "contextual-positive": "contextual-positive",
    "contextual-positive:d=5": "contextual-positive:d=5",
    "custom": "custom",
    "custom:beige_square=0.5, purple_circle=1": "custom:purple_circle=1,beige_square=0.5",
    "custom:purple_circle=1,blue_square=-1,step_cost=0.1": "custom:purple_circle=1",
    "custom:step_cost=0": "custom:step_cost=0",
    "custom:blue_circle=0.3,step_cost=0.25": "custom:blue_circle=0.3,step_cost=0.25",
}


@pytest.mark.parametrize("text", sorted(ROUND_TRIPS))
def test_texts_are_canonical_and_round_trip(text: str) -> None:
    p = Preference(text, 3)
    assert p.text == p.preset == preset_text(text) == ROUND_TRIPS[text]
    again = Preference(p.text, 3)
    assert again == p and hash(again) == hash(p) and again.text == p.text
    assert np.array_equal(
        again.values(again.context(np.random.default_rng(1))),
        p.values(p.context(np.random.default_rng(1))),
    )
    assert again.step_cost == p.step_cost and again.context_dim == p.context_dim


def test_every_example_and_name() -> None:
    assert {e.partition(":")[0] for e in EXAMPLES} == set(PRESETS)
    for text in EXAMPLES:
        p = Preference(text, 0)
        assert p.text == text and p.name == text.partition(":")[0]
        assert p.contextual == (p.context_dim is not None)
    assert Preference("paper", 0) != Preference("paper-contextual", 0)
    assert Preference("paper-contextual", 0) != Preference("paper-contextual", 1)
    assert Preference("paper-contextual:d=100", 0) == Preference("paper-contextual", 0)


def test_numbers_round_trip_exactly() -> None:
    for x in (0.1, 1 / 3, 2 / 3 * 1e-7, 1.0 - 2**-52, 123456.789):
        if x <= 2:
            p = Preference(f"unequal:dv={x!r}", 0)
            assert p.params["dv"] == x and Preference(p.text, 0).params["dv"] == x
        c = Preference(values_preset([x, -1, -1, -x, 2, -1], x), 0)
        assert c.values().tolist() == [x, -1, -1, -x, 2, -1] and c.step_cost == x
        assert Preference(c.text, 0) == c


def test_what_each_preset_is() -> None:
    unequal = Preference("unequal:dv=0.3", 0)
    assert unequal.values().tolist() == [1, -1, -1, 0.7, -1, -1] and unequal.step_cost == 0.1
    assert not unequal.contextual and unequal.context(np.random.default_rng(0)) is None
    custom = Preference("custom:purple_square=2,blue_circle=-0.5,step_cost=0.2", 0)
    assert custom.values().tolist() == [-1, 2, -1, -1, -0.5, -1] and custom.step_cost == 0.2
    assert Preference("custom", 0).values().tolist() == [-1] * len(OBJECTS)
    for name in ("paper-contextual", "contextual-positive"):
        for d in (1, 5, 100):
            p = Preference(f"{name}:d={d}", 9)
            x = p.context(np.random.default_rng(2))
            assert p.contextual and p.context_dim == d and x.shape == (d,)
            assert 0 <= x.min() and x.max() <= CONTEXT_HIGH
            v = p.values(x)
            others = np.delete(v, [OBJECTS.index("purple_circle"), OBJECTS.index("beige_square")])
            assert np.all(others == -1) and p.step_cost == 0.1
            purple, beige = v[OBJECTS.index("purple_circle")], v[OBJECTS.index("beige_square")]
            if name == "paper-contextual":
                assert purple + beige == pytest.approx(0)
            else:
                assert purple > 0 and beige > 0 and purple + beige == pytest.approx(2)
    # the same hidden direction: contextual-positive's s(x) moves as paper-contextual's
    x = np.random.default_rng(4).uniform(0, CONTEXT_HIGH, (50, CONTEXT_DIM))
    a, b = Preference("paper-contextual", 5), Preference("contextual-positive", 5)
    assert np.array_equal(
        np.argsort([a.hidden(c) for c in x]), np.argsort([b.hidden(c) for c in x])
    )


def test_custom_preset_builds_the_command_lines_text() -> None:
    assert custom_preset("purple_circle=1, beige_square=0.5") == (
        "custom:purple_circle=1,beige_square=0.5"
    )
    assert custom_preset("purple_circle=1", 0.05) == "custom:purple_circle=1,step_cost=0.05"
    assert custom_preset("purple_circle=1", "0.1") == "custom:purple_circle=1"
    assert custom_preset("", 0.2) == "custom:step_cost=0.2"
    assert values_preset(Preference("paper", 0).values(), 0.1) == (
        "custom:purple_circle=1,beige_square=1"
    )
    with pytest.raises(ValueError, match="step_cost must be a finite number >= 0, got '-1'"):
        custom_preset("purple_circle=1", -1)
    with pytest.raises(ValueError, match="step_cost must be a finite number >= 0, got 'inf'"):
        values_preset([0] * 6, math.inf)
    with pytest.raises(ValueError, match="one per object"):
        values_preset([0] * 5, 0.1)


def test_preset_for() -> None:
    assert preset_for("hoo") == "paper" and preset_for("linucb") == "paper-contextual"


# --- bad input ----------------------------------------------------------------------------------

BAD = {  # a text: what its error says
    "nope": "unknown preset 'nope' in 'nope'; presets: paper, paper-contextual[:d=D]",
    "": "unknown preset ''",
    "Paper": "unknown preset 'Paper'",
    "paper:d=5": "preset paper takes no parameter 'd' ('paper:d=5'); it takes no parameters",
    "paper:": "a preset's parameters are written paper:KEY=VALUE,...; got ''",
    "unequal": "preset unequal needs dv: unequal:dv=DV with 0 <= DV <= 2",
    "unequal:d=5": "preset unequal takes no parameter 'd' ('unequal:d=5'); it takes dv",
    "unequal:dv=3": "dv must be in [0, 2], got '3'",
    "unequal:dv=-0.1": "dv must be in [0, 2], got '-0.1'",
    "unequal:dv=nan": "dv must be a finite number, got 'nan'",
    "unequal:dv=inf": "dv must be a finite number, got 'inf'",
    "unequal:dv=x": "dv must be a finite number, got 'x'",
    "unequal:dv=0.1,dv=0.2": "dv is given twice",
    "unequal:dv": "a preset's parameters are written unequal:KEY=VALUE,...; got 'dv'",
    "paper-contextual:d=0": "d (the context dimension) must be a whole number in [1, 10000], "
    "got '0'",
    "paper-contextual:d=2.5": "must be a whole number in [1, 10000], got '2.5'",
    "paper-contextual:d=10001": "must be a whole number in [1, 10000], got '10001'",
    "contextual-positive:dv=1": "preset contextual-positive takes no parameter 'dv'",
    "custom:red_circle=1": "preset custom takes no parameter 'red_circle'",
    "custom:purple_circle=nan": "purple_circle must be a finite number, got 'nan'",
    "custom:purple_circle=1e999": "purple_circle must be a finite number, got '1e999'",
    "custom:step_cost=-0.1": "step_cost must be a finite number >= 0, got '-0.1'",
    "custom:step_cost=inf": "step_cost must be a finite number >= 0, got 'inf'",
    "custom:step_cost=cheap": "step_cost must be a finite number >= 0, got 'cheap'",
    "custom:purple_circle=1,purple_circle=2": "purple_circle is given twice",
}


@pytest.mark.parametrize("text", sorted(BAD))
def test_bad_input_is_one_clear_error(text: str) -> None:
    with pytest.raises(ValueError, match=re.escape(BAD[text])):
        Preference(text, 0)
    with pytest.raises(ValueError, match=re.escape(BAD[text])):
        preset_text(text)


def test_bad_seeds_contexts_and_types() -> None:
    with pytest.raises(ValueError, match="a preset is a string"):
        Preference(None, 0)  # type: ignore[arg-type]
    for seed in (-1, 1.5, True, "0"):
        with pytest.raises(ValueError, match="seed must be a whole number >= 0"):
            Preference("paper", seed)  # type: ignore[arg-type]
    p = Preference("paper-contextual:d=5", 0)
    with pytest.raises(ValueError, match="needs a context of 5 numbers"):
        p.values()
    with pytest.raises(ValueError, match="needs a context of 5 finite numbers, got shape"):
        p.values(np.zeros(100))
    with pytest.raises(ValueError, match="needs a context of 5 finite numbers"):
        p.values(np.array([0, 1, 2, 3, np.nan]))
    with pytest.raises(ValueError, match="context-free"):
        Preference("paper", 0).hidden(np.zeros(100))
    with pytest.raises(AttributeError):
        p.preset = "paper"  # type: ignore[misc]


# --- the paper's presets are what they were -----------------------------------------------------


def old_values(preset: str, seed: int, context: np.ndarray | None) -> np.ndarray:
    """The values as lab/loop/preferences.py computed them before presets took parameters."""
    values = np.full(6, -1.0)
    purple, beige = OBJECTS.index("purple_circle"), OBJECTS.index("beige_square")
    if preset == "paper":
        values[[purple, beige]] = 1.0
        return values
    u = np.random.default_rng([seed, 7]).normal(size=100)
    direction = u / np.linalg.norm(u)
    spread = 5.0 / np.sqrt(12.0)
    s = 1.0 / (1.0 + np.exp(-2.0 * direction @ (context - 5.0 / 2) / spread))
    values[purple], values[beige] = 2 * s - 1, 1 - 2 * s
    return values


def old_context(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(0.0, 5.0, 100)


@pytest.mark.parametrize("seed", [0, 1, 11, 2026, 4294967295])
def test_paper_presets_are_bit_identical_to_before(seed: int) -> None:
    paper = Preference("paper", seed)
    assert paper.values().tolist() == old_values("paper", seed, None).tolist()
    assert paper.step_cost == 0.1 and paper.context(np.random.default_rng(0)) is None
    for text in ("paper-contextual", "paper-contextual:d=100"):
        p = Preference(text, seed)
        new_rng, old_rng = np.random.default_rng([seed, 1]), np.random.default_rng([seed, 1])
        for _ in range(5):
            x, y = p.context(new_rng), old_context(old_rng)
            assert np.array_equal(x, y)
            assert p.values(x).tolist() == old_values("paper-contextual", seed, y).tolist()
        for x in (np.zeros(100), np.full(100, 2.5), np.full(100, 5.0)):
            assert p.values(x).tolist() == old_values("paper-contextual", seed, x).tolist()


# --- the best weights docs/presets.md states ----------------------------------------------------


@pytest.fixture(scope="module")
def truth() -> Truth:
    return Truth(load_source("oracle"), LAYOUTS)


@pytest.mark.parametrize("text", CONTEXT_FREE)
def test_context_free_best_weights_are_as_documented(truth: Truth, text: str) -> None:
    p = Preference(text, 0)
    mu = truth.curve(p.values(), p.step_cost)
    w, low, high = best_of(mu)
    documented, doc_low, doc_high = DOCUMENTED_BEST[text]
    assert doc_low <= w <= doc_high  # the best weight is in the documented tie interval
    assert mu[round(documented * 100)] >= mu.max() - TIE  # and the documented w* is tied
    assert (low, high) == pytest.approx((doc_low, doc_high), abs=0.015)


@pytest.mark.parametrize("text", DOCUMENTED_LAB_BEST)
def test_the_labs_best_weights_are_as_documented(truth: Truth, text: str) -> None:
    p = Preference(text, 0)
    w, low, high = lab_best(truth, p.values(), p.step_cost)
    assert (w, low, high) == pytest.approx(DOCUMENTED_LAB_BEST[text], abs=0.015)


@pytest.mark.parametrize("text", CONTEXTUAL)
def test_contextual_shares_are_as_documented(truth: Truth, text: str) -> None:
    summary = contextual_summary(truth, text, CONTEXTS)
    interior, middle_interior, edges = DOCUMENTED_SHARES[text]
    assert summary["interior"] == pytest.approx(interior, abs=0.01)
    assert summary["middle_interior"] == pytest.approx(middle_interior, abs=0.01)
    assert summary["edges"] == pytest.approx(edges, abs=0.01)
    if text.startswith("contextual-positive"):
        # the goal: w*(x) inside [0.2, 0.8] in most contexts, by either definition
        assert min(summary["interior"], summary["middle_interior"]) >= 0.5


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="Print docs/presets.md's numbers.")
    parser.add_argument("--layouts", type=int, default=LAYOUTS)
    parser.add_argument("--contexts", type=int, default=CONTEXTS)
    parser.add_argument("--full", action="store_true", help="every context-free curve on GRID")
    args = parser.parse_args()
    measure(args.layouts, args.contexts, args.full)
