"""How good the shipped skills are, against the exact oracle, on 1,000 layouts not trained on.

    python benchmarks/skill_quality.py [--library DIR] [--layouts 1000] [--threads 1]

For each skill: its greedy policy's success rate (goal object picked up), its mean return as a
fraction of the optimal mean return (shortest paths), and mean |Q - Q*| over all free cells and
actions of 100 layouts. Then the composition of the purple-circle and beige-square skills for
w in {0.0, 0.1, ..., 1.0}: the composed-DQN policy's mean return under the paper's preference
(both worth +1, the other objects -1, 0.1 a step) against the composed-oracle policy's, which
composes the oracle's Q of the same two tasks by the same Eq. 9 at the same tau.
Goals: success >= 99%, return >= 97% of optimal, composition within 3% for every w.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import skills
from lab.env.game import random_layouts, task_rewards
from lab.oracle.evaluate import evaluate_skill, play_greedy
from lab.oracle.exact import greedy_returns, soft_value_iteration

EVAL_SEED = 2**31 - 1  # training draws layouts from its own seeded envs, never this stream


def load_pair(library: Path | None) -> list[skills.Skill]:
    names = ("purple_circle", "beige_square")
    return [skills.load(library / name if library else name) for name in names]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--library", type=Path, default=None, help="a skill directory")
    parser.add_argument("--layouts", type=int, default=1000, help="evaluation layouts")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    args = parser.parse_args()
    layouts = random_layouts(np.random.default_rng(EVAL_SEED), args.layouts)
    pair = load_pair(args.library)
    with skills.use_threads(args.threads):
        header = ("skill", "success", "return", "optimal", "ratio", "|Q-Q*|")
        print("{:16} {:>8} {:>8} {:>8} {:>7} {:>7}".format(*header))
        for skill in pair:
            q = skill.q
            s = evaluate_skill(
                lambda f, q=q: q(f).numpy(), skill.task, skill.tau, skill.gamma, layouts
            )
            met = s["success_rate"] >= 0.99 and s["return_ratio"] >= 0.97
            print(
                f"{skill.task:16} {s['success_rate']:8.1%} {s['mean_return']:8.4f} "
                f"{s['optimal_mean_return']:8.4f} {s['return_ratio']:7.1%} "
                f"{s['mean_abs_q_error']:7.4f}  {'met' if met else 'MISSED'}"
            )
        tau = pair[0].tau
        task = "|".join(skill.task for skill in pair)
        oracle_qs = np.stack(
            [soft_value_iteration(layouts, task_rewards(s.task), tau).q for s in pair]
        )
        preference = task_rewards(task)
        print(f"\ncomposition of {task} by Eq. 9 (tau {tau}), mean return under the paper preset:")
        print(f"{'w':>5} {'DQN':>8} {'oracle':>8} {'ratio':>7}")
        worst = 0.0
        for w in np.round(np.linspace(0, 1, 11), 1):
            weights = [w, 1 - w]
            dqn, *_ = play_greedy(
                lambda f, weights=weights: skills.compose_skills(pair, weights, f).numpy(),
                layouts,
                task,
            )
            composed = skills.compose(oracle_qs, weights, tau)
            dqn_mean, oracle_mean = (
                dqn.mean(),
                greedy_returns(composed, layouts, preference)[0].mean(),
            )
            worst = max(worst, abs(dqn_mean - oracle_mean) / abs(oracle_mean))
            print(f"{w:5.1f} {dqn_mean:8.4f} {oracle_mean:8.4f} {dqn_mean / oracle_mean:7.1%}")
        print(f"largest gap {worst:.2%}: {'met' if worst <= 0.03 else 'MISSED'} (goal: within 3%)")


if __name__ == "__main__":
    main()
