"""What the page of `lab gui` writes (markdown), from the session's numbers, for any number of
skills: two skills' weights read as one w (the first skill's), more as a vector on the simplex.

    skills_text   the skills composed, in the order of their weights, their tau and the rule
    weights_text  the manual weights on the simplex, and tau
    oracle_text   mu at the manual weights and w*: two skills, w* with its interval (the plot
                  shows mu(w)); more, w* (the tied weights' centre), how many are tied, and the
                  grid's best weights (`top_table`)
    context_text  x, a contextual bandit's weight for it and the oracle's w*(x)
    status_text   the agent's step, action, return
    run_text      a bandit run: t, mean R, the last and the estimated weights, regret
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

import skills
from lab.env.game import ACTION_NAMES, OBJECTS
from lab.gui import pictures
from lab.loop.specs import value_text, vector_text

if TYPE_CHECKING:
    from lab.gui.background_run import BackgroundRun
    from lab.gui.session import Session

TOP = 5
"""Grid weights the table of the best shows (three or more skills)."""
HELP = """\
**Eq. 9** composes the skills' soft Q-functions with weights w (w_i >= 0, summing to 1):
Q_w(s, a) = tau log sum_i w_i exp(Q_i(s, a) / tau), a soft maximum of the skills' values,
each shifted by tau log w_i; the agent acts greedily on Q_w. No new learning: only w changes.

- **w**: how much each skill counts. Two skills: w is the first's weight, the second gets
  1 - w (drag the slider or type w). More: a slider each, put on the simplex.
- **tau**: the composition's temperature. A weight moves Q by tau log w only, so at a small
  tau (the skills' 0.05) w matters only where the skills' values nearly tie.
- **The oracle**: the exact expected return mu(w) of the composed greedy agent, every weight
  of the grid played on the same fixed random layouts (their number is in Skills), under the
  preference's object values and step cost.
- **mu(w)** (Preferences, two skills): the blue curve; **w\\*** (red) is the middle of the
  weights within a standard error of the best (the orange interval); the black point is your
  w. Contextual presets: mu and w\\*(x) follow the context x.
- **Value maps** (Watch): max_a Q(s, a) with the agent on each free cell, the composed map
  first, then each skill's, on one colour scale (blue lowest, yellow highest: the caption
  gives both ends); the walls black, the agent's cell outlined. The 3-D board's floor shows
  the composed map.
- **Bandit mode**: Algorithm 1. Each iteration the bandit picks w_t, one episode is played on
  Q_(w_t), and its return R_t updates the bandit; the plot shows w_t, R_t, their running mean
  and mu\\* (dashed), the best a bandit that knew w\\* would average. "Watch its episodes"
  replays the run's latest episode in Watch.
- **Typed numbers** are used exactly as typed, or refused with a message beside the field
  (the value in use stays). **Downloads** go to your browser, and a state comes back by upload:
  the page writes no file on the server.
"""
"""The Help panel: what Eq. 9 does, what w, tau, the oracle and mu(w) mean, how to read the
value maps and the bandit's plot."""


def skills_text(session: Session) -> str:
    names = ", ".join(f"**{name}**" for name in session.source.names)
    loading = f" · **{session.loading_text()}**" if session.loading else ""
    n = len(session.source.names)
    return (
        f"{n} skills, in the order of their weights: {names} from **{session.skills_spec}**, "
        f"tau **{session.source.tau:g}**, composed by {skills.RULE_NAMES[session.rule]}; the "
        f"oracle's truth over {session.truth_layouts} layouts{loading}"
    )


def waiting_text(session: Session) -> str:
    """What the oracle's numbers wait for, before the first truth is ready."""
    return f"oracle: {session.loading_text() or 'no truth: load skills'}"


def weights_text(session: Session) -> str:
    w, names = session.weights, session.source.names
    if len(w) == 2:
        return (
            f"**w = {w[0]:.2f}** on the simplex: {names[0]} w = {w[0]:.2f}, {names[1]} 1 - w = "
            f"{w[1]:.2f}; tau {session.tau:g}"
        )
    each = ", ".join(f"{name} {wi:.2f}" for name, wi in zip(names, w, strict=True))
    return (
        f"**w = {vector_text(w)}** on the simplex (each slider over their sum): {each}; "
        f"tau {session.tau:g}"
    )


def oracle_text(session: Session) -> str:
    """The oracle's numbers under the preference now (see the module docstring)."""
    w, best, tau = session.weights, session.best, session.source.tau
    if best is None:
        return waiting_text(session)
    mu, se = session.oracle_at(w)
    if len(w) == 2:
        text = (
            f"oracle: **w\\* = {best.midpoint:.2f}** (within a standard error of the best: "
            f"[{best.low:.2f}, {best.high:.2f}]), mu(w\\*) = {best.mean_reward:.4f} ± "
            f"{best.standard_error:.4f} · your w = {w[0]:.2f}: mu = {mu:.4f} ± {se:.4f} (greedy, "
            f"at the skills' tau {tau:g})"
        )
        return text + pictures.curve_note(session.mu, best.mean_reward)
    centre = np.array(best.centre)
    mu_best, se_best = session.oracle_at(centre / centre.sum())
    grid = len(session.truth.weights)
    if len(best.tied) == 1:
        tied = f"no other of the {grid} grid weights (step 0.1) is within a standard error of it"
    else:
        tied = (
            f"**{len(best.tied)}** of the {grid} grid weights (step 0.1) tie with the best (mu "
            f"within a standard error of its {best.mean_reward:.4f}); w\\* is their centre"
        )
    return "\n".join(
        (
            f"**oracle** (greedy, at the skills' tau {tau:g}):",
            "",
            f"- your **w = {vector_text(w)}: mu = {mu:.4f} ± {se:.4f}**",
            f"- best **w\\* = {vector_text(centre)}**: mu(w\\*) = {mu_best:.4f} ± {se_best:.4f}",
            f"- {tied}",
            "",
            top_table(session),
        )
    )


def top_table(session: Session) -> str:
    """The grid's `TOP` weight vectors by mu, best first, as a markdown table."""
    mu, se, weights = session.mu, session.mu_se, session.truth.weights
    tied = {tuple(np.round(w, 6)) for w in session.best.tied}
    rows = [f"the grid's best {TOP} (w in the order above):", "", "| w | mu ± SE | tied |"]
    rows.append("|:--|:-:|:-:|")
    for k in np.argsort(-mu, kind="stable")[:TOP]:
        mark = "yes" if tuple(np.round(weights[k], 6)) in tied else ""
        rows.append(f"| {vector_text(weights[k])} | {mu[k]:.4f} ± {se[k]:.4f} | {mark} |")
    return "\n".join(rows)


def context_text(session: Session) -> str:
    best = session.context_best
    if best is None:
        oracle = waiting_text(session)
    elif session.truth.n_skills == 2:
        oracle = (
            f"**oracle** w\\*(x) = {best.midpoint:.2f} [{best.low:.2f}, {best.high:.2f}] "
            f"(mu {best.mean_reward:.4f})"
        )
    else:
        oracle = (
            f"**oracle** w\\*(x) = {vector_text(best.centre)} (of {len(best.tied)} tied grid "
            f"weight{'s' if len(best.tied) > 1 else ''}; mu {best.mean_reward:.4f})"
        )
    if session.bandit_weight is None and session.context_bandit:
        bandit = "**bandit**: asking ..."
    elif session.bandit_weight is None:
        bandit = "**bandit**: none yet (start linucb or lints in Bandit mode, or load a state)"
    else:
        live = session.context_bandit == "run"
        source = session.run.bandit if live else session.loaded
        where = f"{source.name}, {'live run' if live else 'loaded'}, t = {source.t}"
        bandit = f"**bandit** ({where}) {session.weight_text(session.bandit_weight)}"
    mean = float(session.context.mean())
    return f"x: 100 numbers in [0, 5], mean {mean:.2f}\n\n{bandit} · {oracle}"


def status_text(session: Session) -> str:
    took = ACTION_NAMES[session.action] if session.action is not None else "-"
    if session.over:
        what = OBJECTS[session.collected] if session.collected >= 0 else "nothing"
        now = f"episode over: collected **{what}** ({session.weight_text()})"
    else:
        now = f"next: **{ACTION_NAMES[session.next_action]}** ({session.weight_text()})"
    state = "playing" if session.playing else "paused"
    lines = [
        f"step **{session.steps}** · took **{took}** · return **{session.ret:.2f}** · {state}",
        now,
        f"last {session.last_episode}" if session.last_episode else "no episode finished yet",
    ]
    return "\n\n".join(lines)


def run_text(session: Session, run: BackgroundRun) -> str:
    view, spec = run.view, run.spec
    # as typed, in the person's order
    params = ", ".join(f"{k}={value_text(v)}" for k, v in spec.params.items()) or "defaults"
    lines = [
        f"**{spec.bandit}** ({params}), {spec.preset}, seed {spec.seed}: "
        f"**t = {view.t}** / {run.iterations}, {run.state}"
    ]
    if view.t:
        last = session.weight_text(view.weights[-1]).removeprefix("w = ")
        estimate = (
            f" · estimate {session.weight_text(view.estimate)}" if view.estimate is not None else ""
        )
        lines.append(
            f"mean R {np.mean(view.rewards):.4f} · last w {last} · regret {view.regret:.2f}"
            + estimate
        )
    lines.append(f"recording: {run.record}" if run.record else "not recorded (no --record)")
    return "\n\n".join(lines)
