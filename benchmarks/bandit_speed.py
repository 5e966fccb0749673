"""Time per round (select + update) of the eight bandits, against baselines run alongside.

    python benchmarks/bandit_speed.py

1. Every algorithm at T = 1000 rounds with its default parameters (contextual: 11 arms,
   d = 100, contexts in [0, 5]^100), median of 3 runs.
2. HOO at T = 1k, 5k, 20k: ours updates U and B along the played path only; the baseline, built
   here, recomputes every node's U and B every round (the paper's Fig. 1 literally, and what
   PyXAB's T_HOO does). Both are timed over further rounds from the same tree of T rounds and
   must choose the same points; the ratio shows ours stays O(depth) while the baseline grows
   with the tree.
3. LinUCB (11 arms, d = 100): ours (Sherman-Morrison) against a baseline that re-inverts A with
   np.linalg.inv after each update (as MABWiser does), and MABWiser itself when installed.

4. Batched (``bandits.Batch``), the sweep's sizes: 25 runs per algorithm (Table 1's five
   settings x the paper's five seeds), microseconds per round and run against the goals (finite
   <= 5, HOO <= 15 at T = 1k, 10k and 100k, LinUCB <= 30 and LinTS <= 60 at d = 100, 11
   arms), beside the same bandits advanced one at a time, one MABWiser bandit (UCB1, Softmax,
   LinUCB, LinTS) and PyXAB's T_HOO per round. Every batch is checked to choose what its
   bandits choose alone, for its first rounds. These are CPU times (``time.process_time``,
   baselines too): on a shared machine they move less with its load than wall-clock times do.

BLAS runs on one thread (``OPENBLAS_NUM_THREADS`` etc. default to 1 here; set them to override):
on a busy 2-core machine multi-threaded OpenBLAS makes the matrix baselines (and MABWiser) up to
~50x slower and the numbers meaningless. Finishes in a few minutes on two cores.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy loads its BLAS

import statistics  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

import bandits  # noqa: E402
from bandits.hoo import HOO  # noqa: E402
from bandits.linear import LinUCB  # noqa: E402
from lab.loop.paper import PAPER_SEEDS, TABLE_1  # noqa: E402

D = 100


class NaiveHOO(HOO):
    """Baseline: after every round, recompute U and B of every node of the tree."""

    def _learn(self, choice: int, reward: float, x: np.ndarray | None) -> None:
        super()._learn(choice, reward, x)
        self._refresh_all()


class InverseLinUCB(LinUCB):
    """Baseline: keep A per arm and re-invert it with np.linalg.inv after every update."""

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        self.A = np.tile(np.eye(self.context_dim) * self.l2_lambda, (self.n_arms, 1, 1))

    def _learn(self, choice: int, reward: float, x: np.ndarray | None) -> None:
        assert x is not None
        self.A[choice] += np.outer(x, x)
        self.A_inv[choice] = np.linalg.inv(self.A[choice])
        self.b[choice] += reward * x
        self.theta[choice] = self.A_inv[choice] @ self.b[choice]
        self.counts[choice] += 1


def reward_of(w: np.ndarray, noise: float) -> float:
    return float(np.clip(0.5 - abs(w[0] - 0.4) + noise, -1.0, 1.0))


def run(b: bandits.Bandit, rounds: int, seed: int = 0) -> tuple[float, list[float]]:
    """Seconds per round over ``rounds`` rounds, and the first weights chosen."""
    rng = np.random.default_rng(seed)
    noise = 0.1 * rng.standard_normal(rounds)
    contexts = rng.uniform(0.0, 5.0, (rounds, D)) if b.takes_context else [None] * rounds
    chosen = []
    start = time.perf_counter()
    for t in range(rounds):
        x = contexts[t]
        w = b.select(x)
        b.update(w, reward_of(w, noise[t]), x)
        chosen.append(float(w[0]))
    return (time.perf_counter() - start) / rounds, chosen


def median_time(factory: Callable[[], bandits.Bandit], rounds: int, repeats: int = 3) -> float:
    return statistics.median(run(factory(), rounds)[0] for _ in range(repeats))


def table(title: str, header: tuple[str, ...], rows: list[tuple[str, ...]]) -> None:
    widths = [max(len(str(c)) for c in col) for col in zip(header, *rows, strict=True)]
    print(f"\n{title}")
    for row in (header, tuple("-" * w for w in widths), *rows):
        print("  ".join(str(c).rjust(w) for c, w in zip(row, widths, strict=True)))


def every_algorithm() -> None:
    rows = []
    for name in bandits.NAMES:
        per_round = median_time(lambda name=name: bandits.make(name, seed=0), 1000)
        rows.append((name, f"{per_round * 1e6:.1f}"))
    table("Every algorithm, T = 1000 (default parameters)", ("bandit", "us/round"), rows)


def hoo_scaling(window: int = 200, naive_window: int = 40) -> None:
    rows = []
    for rounds in (1000, 5000, 20000):
        grown = bandits.make("hoo", seed=0, v1=0.2, rho=0.8)
        whole_run, _ = run(grown, rounds)
        state = grown.state_dict()
        fast = bandits.from_state_dict(state)
        naive = NaiveHOO(seed=0, **state["params"])
        naive.load_state_dict(state)
        fast_time, fast_points = run(fast, window, seed=1)
        naive_time, naive_points = run(naive, naive_window, seed=1)
        assert fast_points[:naive_window] == naive_points, "the baseline must choose the same"
        rows.append(
            (
                f"{rounds}",
                f"{len(grown.info()['depth'])}",
                f"{whole_run * 1e6:.1f}",
                f"{fast_time * 1e6:.1f}",
                f"{naive_time * 1e6:.0f}",
                f"{naive_time / fast_time:.0f}x",
            )
        )
    table(
        f"HOO (v1 0.2, rho 0.8): path-only update (rounds T+1..T+{window}) vs recomputing "
        f"every node (rounds T+1..T+{naive_window}, the same choices)",
        ("T", "nodes", "us/round 1..T", "ours us/round", "naive us/round", "naive/ours"),
        rows,
    )
    try:
        from PyXAB.algos.HOO import T_HOO
    except ImportError:
        print("PyXAB not installed: no T_HOO reference")
        return
    pyxab = T_HOO(nu=0.2, rho=0.8, rounds=1000, domain=[[0.0, 1.0]])
    noise = 0.1 * np.random.default_rng(0).standard_normal(1000)
    start = time.perf_counter()
    for t in range(1000):
        point = pyxab.pull(t)
        pyxab.receive_reward(t, reward_of(np.array(point), noise[t]))
    per_round = (time.perf_counter() - start) / 1000
    print(f"reference: PyXAB T_HOO (rounds=1000, same v1, rho): {per_round * 1e6:.0f} us/round")


def linucb_speed() -> None:
    rounds = 300
    ours = median_time(lambda: bandits.make("linucb", seed=0), rounds)
    inverse = median_time(lambda: InverseLinUCB(seed=0), rounds)
    rows = [
        ("ours (Sherman-Morrison)", f"{ours * 1e6:.0f}", "1.0x"),
        ("np.linalg.inv per update", f"{inverse * 1e6:.0f}", f"{inverse / ours:.1f}x"),
    ]
    try:
        from mabwiser.mab import MAB, LearningPolicy
    except ImportError:
        rows.append(("MABWiser LinUCB", "not installed", "-"))
    else:
        rng = np.random.default_rng(0)
        contexts = rng.uniform(0.0, 5.0, (rounds, D))
        mab = MAB(list(range(11)), LearningPolicy.LinUCB(alpha=1.0, l2_lambda=1), seed=0)
        mab.fit([0], [0.0], contexts[:1])
        start = time.perf_counter()
        for x in contexts:
            arm = mab.predict(x[None, :])
            mab.partial_fit([arm], [reward_of(np.array([arm / 10]), 0.0)], x[None, :])
        mabwiser = (time.perf_counter() - start) / rounds
        rows.append(("MABWiser LinUCB online", f"{mabwiser * 1e6:.0f}", f"{mabwiser / ours:.1f}x"))
    table(
        f"LinUCB, 11 arms, d = {D}, {rounds} rounds (predict + update)",
        ("implementation", "us/round", "vs ours"),
        rows,
    )


GOALS_US = {"ucb": 5, "softmax": 5, "exp3": 5, "thompson": 5, "hoo": 15, "linucb": 30, "lints": 60}
"""Goals per round and run of the batched bandits, in microseconds."""


def sweep_runs(name: str) -> list[bandits.Bandit]:
    """Table 1's settings of ``name`` x the paper's seeds, as a sweep builds them."""
    return [bandits.make(name, seed=s, **params) for params in TABLE_1[name] for s in PAPER_SEEDS]


def batch_rounds(batch: bandits.Batch, rounds: range, seed: int = 0) -> tuple[float, list]:
    """CPU seconds per round and run in select and update over ``rounds`` (the rewards, as
    ``reward_of``'s, and contexts are made outside the clock), and each round's weights."""
    n = len(batch)
    rng = np.random.default_rng(seed)
    noise = 0.1 * rng.standard_normal((len(rounds), n))
    contextual = batch.members[0].takes_context
    chosen = []
    spent = 0.0
    for t in range(len(rounds)):
        contexts = list(rng.uniform(0.0, 5.0, (n, D))) if contextual else [None] * n
        start = time.process_time()
        w = batch.select(contexts)
        spent += time.process_time() - start
        rewards = np.clip(0.5 - np.abs(w[:, 0] - 0.4) + noise[t], -1.0, 1.0)
        start = time.process_time()
        batch.update(w, rewards, contexts)
        spent += time.process_time() - start
        chosen.append(w[:, 0].tolist())
    return spent / (len(rounds) * n), chosen


class OneByOne:
    """The baseline for a batch: its bandits advanced one at a time (as a loop over runs did)."""

    def __init__(self, members: list[bandits.Bandit]) -> None:
        self.members = members

    def __len__(self) -> int:
        return len(self.members)

    def select(self, contexts: list) -> np.ndarray:
        return np.stack([b.select(x) for b, x in zip(self.members, contexts, strict=True)])

    def update(self, w: np.ndarray, rewards: np.ndarray, contexts: list) -> None:
        for b, row, r, x in zip(self.members, w, rewards, contexts, strict=True):
            b.update(row, float(r), x)


def same_as_alone(name: str, rounds: int) -> None:
    """The batch's first rounds choose exactly what each of its bandits chooses alone."""
    _, together = batch_rounds(bandits.Batch(sweep_runs(name)), range(rounds))
    rng = np.random.default_rng(0)
    noise = 0.1 * rng.standard_normal((rounds, len(together[0])))
    alone = sweep_runs(name)
    for t in range(rounds):
        contexts = list(rng.uniform(0.0, 5.0, (len(alone), D))) if alone[0].takes_context else None
        for i, b in enumerate(alone):
            x = None if contexts is None else contexts[i]
            w = b.select(x)
            assert float(w[0]) == together[t][i], f"{name}: run {i} differs in round {t}"
            b.update(w, reward_of(w, noise[t, i]), x)


def mabwiser_round(policy: Any, rounds: int, contextual: bool) -> float | None:
    """Seconds per round (predict + partial_fit) of one MABWiser bandit over 11 arms."""
    try:
        from mabwiser.mab import MAB
    except ImportError:
        return None
    rng = np.random.default_rng(0)
    contexts = rng.uniform(0.0, 5.0, (rounds, D)) if contextual else [None] * rounds
    mab = MAB(list(range(11)), policy, seed=0)
    mab.fit([0], [0.0], contexts[:1] if contextual else None)
    start = time.process_time()
    for x in contexts:
        shaped = None if x is None else x[None, :]
        arm = mab.predict(shaped)
        mab.partial_fit([arm], [reward_of(np.array([arm / 10]), 0.0)], shaped)
    return (time.process_time() - start) / rounds


def pyxab_round(rounds: int = 1000) -> float | None:
    """Seconds per round of PyXAB's T_HOO (v1 0.2, rho 0.8) over ``rounds`` rounds."""
    try:
        from PyXAB.algos.HOO import T_HOO
    except ImportError:
        return None
    pyxab = T_HOO(nu=0.2, rho=0.8, rounds=rounds, domain=[[0.0, 1.0]])
    noise = 0.1 * np.random.default_rng(0).standard_normal(rounds)
    start = time.process_time()
    for t in range(rounds):
        point = pyxab.pull(t)
        pyxab.receive_reward(t, reward_of(np.array(point), noise[t]))
    return (time.process_time() - start) / rounds


def verdict(
    name: str, label: str, per_run: float, alone: float, baseline: float | None
) -> tuple[str, ...]:
    goal = GOALS_US[name]
    ratio = "-" if baseline is None else f"{baseline / per_run:.0f}x"
    met = "met" if per_run * 1e6 <= goal else "MISSED"
    return (label, f"{per_run * 1e6:.1f}", f"<= {goal}", met, f"{alone * 1e6:.1f}", ratio)


def batched() -> None:
    from mabwiser.mab import LearningPolicy

    policies = {
        "ucb": (LearningPolicy.UCB1(alpha=1.0), False),
        "softmax": (LearningPolicy.Softmax(tau=0.2), False),
        "linucb": (LearningPolicy.LinUCB(alpha=1.0, l2_lambda=1), True),
        "lints": (LearningPolicy.LinTS(alpha=0.01, l2_lambda=1), True),
    }
    rows = []
    for name, rounds in (
        ("ucb", 1000),
        ("softmax", 1000),
        ("exp3", 1000),
        ("thompson", 1000),
        ("linucb", 100),
        ("lints", 100),
    ):
        same_as_alone(name, 20)
        per_run, _ = batch_rounds(bandits.Batch(sweep_runs(name)), range(rounds))
        alone, _ = batch_rounds(OneByOne(sweep_runs(name)), range(rounds))
        policy = policies.get(name)
        baseline = (
            None if policy is None else mabwiser_round(policy[0], min(rounds, 200), policy[1])
        )
        rows.append(verdict(name, f"{name} x25, T={rounds}", per_run, alone, baseline))
    same_as_alone("hoo", 20)
    pyxab = pyxab_round()
    hoo = bandits.Batch(sweep_runs("hoo"))
    done = 0
    for rounds in (1000, 10_000, 100_000):
        batch_rounds(hoo, range(done, rounds - 500), seed=rounds)
        alone, _ = batch_rounds(OneByOne(hoo.members), range(rounds - 500, rounds - 400))
        per_run, _ = batch_rounds(hoo, range(rounds - 400, rounds), seed=rounds + 1)
        done = rounds
        rows.append(verdict("hoo", f"hoo x25, T={rounds}", per_run, alone, pyxab))
    table(
        "Batched, us per round and run (the goal; one by one: the same bandits advanced one "
        "at a time; ratio: a MABWiser bandit's, PyXAB T_HOO's at T=1000, per round, over ours)",
        ("batch", "us/round/run", "goal", "", "one by one", "baseline/ours"),
        rows,
    )


def main() -> None:
    start = time.perf_counter()
    every_algorithm()
    hoo_scaling()
    linucb_speed()
    batched()
    print(f"\ntotal {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
