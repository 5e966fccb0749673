"""How good the shipped skills are, alone and composed, against the exact oracle, on layouts not
trained on.

    python benchmarks/skill_quality.py [--tasks purple_circle,beige_square,blue_circle]
        [--tau 0.05] [--library DIR] [--layouts 1000] [--weights 50] [--threads 1]

For each skill: its greedy policy's success rate (goal object picked up), greedy loops (episodes
that reach the step limit), its mean return as a fraction of the optimal mean return (shortest
paths), and mean |Q - Q*| over all free cells and actions of 100 layouts. Then the composition of
the skills at `--weights` weight vectors drawn uniformly on the simplex (seeded): the composed-DQN
policy's mean return, under the preference that values each composed skill's object +1 (the
others -1, 0.1 a step), against the composed-oracle policy's, which composes the oracle's Q of the
same tasks by the same Eq. 9 at the same tau.
Goals: success >= 99%, return >= 97% of optimal, no loop; composition within 3% for every weight.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import skills
from lab.env.game import check_tasks, random_layouts, task_rewards
from lab.oracle.evaluate import evaluate_skill, play_greedy
from lab.oracle.exact import greedy_returns, soft_value_iteration

EVAL_SEED = 2**31 - 1  # training draws layouts from its own seeded envs, never this stream


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="purple_circle,beige_square,blue_circle")
    parser.add_argument("--tau", type=float, default=skills.DEFAULT_TAU, help="shipped skills'")
    parser.add_argument("--library", type=Path, default=None, help="a skill directory instead")
    parser.add_argument("--layouts", type=int, default=1000, help="evaluation layouts")
    parser.add_argument("--weights", type=int, default=50, help="random weight vectors")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    args = parser.parse_args()
    try:
        names = check_tasks(tuple(args.tasks.split(",")))
    except ValueError as error:
        parser.error(str(error))
    rng = np.random.default_rng(EVAL_SEED)
    layouts = random_layouts(rng, args.layouts)
    chosen = [
        skills.load(args.library / name) if args.library else skills.load(name, tau=args.tau)
        for name in names
    ]
    tau, _ = skills.check_compatible(chosen)
    with skills.use_threads(args.threads):
        header = ("skill", "success", "loops", "return", "optimal", "ratio", "|Q-Q*|")
        print("{:16} {:>8} {:>6} {:>8} {:>8} {:>7} {:>7}".format(*header))
        for skill in chosen:
            q = skill.q
            s = evaluate_skill(
                lambda f, q=q: q(f).numpy(), skill.task, skill.tau, skill.gamma, layouts
            )
            met = s["success_rate"] >= 0.99 and s["return_ratio"] >= 0.97 and not s["loops"]
            print(
                f"{skill.task:16} {s['success_rate']:8.1%} {s['loops']:6d} {s['mean_return']:8.4f} "
                f"{s['optimal_mean_return']:8.4f} {s['return_ratio']:7.1%} "
                f"{s['mean_abs_q_error']:7.4f}  {'met' if met else 'MISSED'}"
            )
        task = "|".join(names)
        oracle_qs = np.stack(
            [soft_value_iteration(layouts, task_rewards(name), tau).q for name in names]
        )
        preference = task_rewards(task)
        print(
            f"\ncomposition of {', '.join(names)} by Eq. 9 (tau {tau:g}) at {args.weights} random "
            f"weights, mean return with {' and '.join(names)} worth +1:"
        )
        print(f"{'weights':>24} {'DQN':>8} {'oracle':>8} {'ratio':>7}")
        worst = 0.0
        for weights in rng.dirichlet(np.ones(len(names)), args.weights):
            dqn, *_ = play_greedy(
                lambda f, weights=weights: skills.compose_skills(chosen, weights, f).numpy(),
                layouts,
                task,
            )
            composed = skills.compose(oracle_qs, weights, tau)
            dqn_mean = dqn.mean()
            oracle_mean = greedy_returns(composed, layouts, preference)[0].mean()
            worst = max(worst, abs(dqn_mean - oracle_mean) / abs(oracle_mean))
            shown = "(" + ", ".join(f"{w:.2f}" for w in weights) + ")"
            print(f"{shown:>24} {dqn_mean:8.4f} {oracle_mean:8.4f} {dqn_mean / oracle_mean:7.1%}")
    print(f"largest gap {worst:.2%}: {'met' if worst <= 0.03 else 'MISSED'} (goal: within 3%)")


if __name__ == "__main__":
    main()
