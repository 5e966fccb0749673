"""Soft DQN from pixels: the soft target, the replay memory, seeding, a short real training, and
`lab train`'s recording of it."""

import dataclasses
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from conftest import STOPPED
from rerun.chunk import RrdReader
from servers import free_ports, receiver

import lab
import lab.commands.train as train_command
import skills
from lab.cli import main
from lab.commands.outputs import writing
from lab.env.game import FRAME_SHAPE, OBJECTS, draw_layouts, random_layouts
from lab.env.vector import CollectVectorEnv
from lab.oracle.evaluate import LOOP_STEPS, play_greedy
from lab.record.reader import read_chunks
from lab.record.training import SERIES, TrainingRecording
from skills.replay import ReplayBuffer
from skills.train import LIMITS, Experience, Limit, denormals_flushed, soft_target

ANY_OBJECT = "|".join(OBJECTS)
RECORDING = Path("recordings/train-purple_circle.rrd")
"""Where `lab train` records a purple circle's training by default (in the working directory)."""


@pytest.fixture(autouse=True)
def in_a_fresh_directory(tmp_path_factory, monkeypatch):
    """Each test in a working directory of its own: `lab train` records to recordings/ there."""
    monkeypatch.chdir(tmp_path_factory.mktemp("cwd"))


def test_soft_target_is_the_kl_to_uniform_value():
    q = torch.tensor([[0.3, -0.2, 0.1, 0.0, 0.5]], dtype=torch.float64)
    tau = 0.2
    expected = tau * math.log(sum(math.exp(v / tau) for v in q[0].tolist()) / 5)
    assert soft_target(q, tau).item() == pytest.approx(expected, abs=1e-12)
    # A uniform Q has value Q itself: the KL to the uniform policy costs nothing there.
    assert soft_target(torch.full((1, 5), 0.7), tau).item() == pytest.approx(0.7)


def test_truncation_is_stored_as_a_bootstrapped_step_and_autoreset_steps_are_dropped():
    env = CollectVectorEnv(4, task=ANY_OBJECT, max_steps=1)
    experience = Experience(env, capacity=100, seed=0)
    layout = [11, 12, 21, 88, 25, 77, 81]  # the agent at (1, 1), nothing under it
    env.reset(options={"layout": layout})
    experience.state = env.state
    experience.step(np.array([0, 0, 0, 0]))  # truncated: max_steps = 1
    experience.step(np.array([1, 1, 1, 1]))  # the autoreset step: not a transition
    experience.step(np.array([4, 4, 4, 4]))  # truncated again, or a pickup where on an object
    memory = experience.memory
    assert memory.size == 8
    assert not memory.terminated[:4].any() and (memory.rewards[:4] == np.float32(-0.1)).all()
    assert np.array_equal(memory.observations[:4], np.tile(layout, (4, 1)))


def test_a_million_compact_transitions_fit_in_far_under_a_gigabyte():
    state = CollectVectorEnv(1).state
    memory = ReplayBuffer(1_000_000, state.shape[1:], state.dtype)
    assert memory.nbytes < 30e6  # 7 + 7 uint8 cells, an action, a reward, a flag
    frames = ReplayBuffer(1_000, (84, 84, 3), np.dtype(np.uint8))
    assert frames.nbytes > 40e6  # the same as frames: 1,000 of them already cost 42 MB


def test_replay_keeps_the_newest_transitions_when_full():
    memory = ReplayBuffer(3, (1,), np.dtype(np.int64))
    for i in range(5):
        one = np.array([i])
        memory.add(one[:, None], one, one, np.array([False]), one[:, None])
    assert memory.size == 3 and sorted(memory.actions.tolist()) == [2, 3, 4]


def short_settings(**changes) -> skills.TrainSettings:
    base = {"steps": 2_000, "envs": 16, "learning_starts": 1_000, "buffer_size": 10_000}
    base.update(updates_per_step=1.0)
    return skills.TrainSettings(**{**base, **changes})


def make_env(task: str, max_steps: int):
    return lambda n: gym.make_vec(lab.ENV_ID, num_envs=n, task=task, max_steps=max_steps)


def test_the_same_seed_gives_the_same_weights():
    def weights(seed):
        settings = short_settings(seed=seed)
        return skills.train(
            make_env("purple_circle", 50), settings, progress=False
        ).network.state_dict()

    first, again, other = weights(3), weights(3), weights(4)
    assert all(torch.equal(first[k], again[k]) for k in first)
    assert not all(torch.equal(first[k], other[k]) for k in first)


def test_training_flushes_denormals_and_then_stops():
    tiny = torch.tensor([1e-40])  # a denormal float32
    with denormals_flushed():
        assert (tiny * 1.0).item() == 0.0
    assert (tiny * 1.0).item() > 0.0


def test_flushing_denormals_leaves_the_weights_as_they_were():
    def weights(flush):
        settings = short_settings(seed=5)
        skill = skills.train(
            make_env("purple_circle", 50), settings, progress=False, flush_denormals=flush
        )
        return skill.network.state_dict()

    flushed, kept = weights(True), weights(False)
    assert all(torch.equal(flushed[k], kept[k]) for k in kept)


def test_bad_training_settings_are_refused():
    with pytest.raises(ValueError, match="tau must be a number in 1e-06..1e.06, got 0"):
        skills.TrainSettings(tau=0)
    with pytest.raises(ValueError, match="envs must be a whole number in 1..4096, got 0"):
        skills.TrainSettings(envs=0)


def bad_values(limit: Limit) -> list:
    values = [None, "1", True, -1, limit.high * 2]
    if limit.above_low:
        values.append(limit.low)
    elif limit.low > 0:
        values.append(limit.low - 1 if limit.whole else limit.low / 2)
    return values + ([1.5, 2.0] if limit.whole else [math.nan, math.inf, -math.inf])


@pytest.mark.parametrize(
    ("name", "value"),
    [(name, value) for name, limit in LIMITS.items() for value in bad_values(limit)],
)
def test_every_training_setting_is_checked(name, value):
    shown = repr(value) if isinstance(value, str) or value is None else value
    with pytest.raises(ValueError, match=re.escape(f"{name} must be {LIMITS[name]}, got {shown}")):
        skills.TrainSettings(**{name: value})


def test_every_setting_has_its_limit_and_numpy_numbers_become_python_ones():
    assert set(LIMITS) == {f.name for f in dataclasses.fields(skills.TrainSettings)}
    settings = skills.TrainSettings(steps=np.int64(20_000), tau=np.float32(0.5))
    assert type(settings.steps) is int and type(settings.tau) is float
    json.dumps(dataclasses.asdict(settings))


def test_training_that_would_make_no_update_is_refused():
    with pytest.raises(ValueError, match=r"steps \(5000\) end before learning_starts \(10000\)"):
        skills.TrainSettings(steps=5_000)
    with pytest.raises(ValueError, match=r"updates_per_step \(0.001\) makes no update in the 313"):
        skills.TrainSettings(steps=20_000, updates_per_step=1e-3)
    with pytest.raises(ValueError, match="makes no update in the 10"):  # ten 0.1s sum to < 1
        skills.TrainSettings(steps=100, envs=10, learning_starts=0, updates_per_step=0.1)
    # The last batched step reaches learning_starts (313 x 32 = 10016): one step of updates.
    assert skills.TrainSettings(steps=9_990).batched_steps == 313
    skills.TrainSettings(steps=100, envs=10, learning_starts=0, updates_per_step=0.1 + 1e-9)


@pytest.mark.slow
def test_a_short_training_learns_to_collect_better_than_random():
    """About 30 s of soft DQN on "collect any object" beats a random policy clearly.

    Measured on these 300 layouts with a 100-step limit: the random policy takes 58 steps on
    average (mean return -5.0), the trained one 18 (-0.85); the test asks for a 2.0 margin.
    """
    settings = short_settings(
        steps=40_000, envs=32, learning_starts=2_000, target_update=50, epsilon_fraction=0.5
    )
    skill = skills.train(make_env(ANY_OBJECT, 100), settings, {"task": ANY_OBJECT}, progress=False)
    layouts = random_layouts(np.random.default_rng(123), 300)
    trained, *_ = play_greedy(lambda f: skill.q(f).numpy(), layouts, ANY_OBJECT, max_steps=100)
    rng = np.random.default_rng(0)
    random_policy, *_ = play_greedy(
        lambda f: rng.random((len(f), 5)), layouts, ANY_OBJECT, max_steps=100
    )
    assert trained.mean() > random_policy.mean() + 2.0, (trained.mean(), random_policy.mean())


TINY = ("--steps", "10048", "--eval-layouts", "5", "--no-progress")
"""A `lab train` of a few seconds: 4 updates after the 10,000 exploring steps."""


def lab_train(capsys, *args: str) -> tuple[int, str, str]:
    """`lab train` with TINY and `args` in this process: its exit status, stdout and stderr."""
    try:
        main(["train", *TINY, *args])
        code = 0
    except SystemExit as stop:
        code = stop.code
    out, err = capsys.readouterr()
    return code, out, err


LAB_MISTAKES = [
    (["--updates-per-step", "0"], "--updates-per-step must be a number in 1e-06..1000.0, got 0.0"),
    (
        ["--updates-per-step", "-1"],
        "--updates-per-step must be a number in 1e-06..1000.0, got -1.0",
    ),
    (
        ["--updates-per-step", "nan"],
        "--updates-per-step must be a number in 1e-06..1000.0, got nan",
    ),
    (["--tau", "inf"], "--tau must be a number in 1e-06..1000000.0, got inf"),
    (["--tau", "0"], "--tau must be a number in 1e-06..1000000.0, got 0.0"),
    (["--steps", "0"], "--steps must be a whole number in 1..10000000000, got 0"),
    (["--steps", "5000"], "--steps 5000, --envs 32 and --updates-per-step 2.0: steps (5000) end"),
    (["--seed", "-1"], "--seed must be a whole number in 0..4294967295, got -1"),
    (["--envs", "0"], "--envs must be a whole number in 1..4096, got 0"),
    (["--threads", "0"], "--threads must be a whole number in 1..256, got 0"),
    (["--eval-layouts", "0"], "--eval-layouts must be a whole number in 1..100000, got 0"),
    (["--episode-steps", "0"], "--episode-steps must be a whole number in 1..1000000, got 0"),
    (["--task", "red_circle"], "unknown task 'red_circle': a task is one or more distinct"),
    (["--task", "purple_circle|purple_circle"], "unknown task 'purple_circle|purple_circle'"),
    (["--out", ""], "--out must name a directory, got ''"),
    (["--out", "{file}"], "--out {file} is a file: give a directory"),
    (["--out", "{file}/lib"], "--out {file}/lib is under {file}, a file: give a directory"),
    (["--record", "{file}/curves.rrd"], "--record {file}/curves.rrd cannot be made: {file} is a"),
    (["--record", "{tmp}"], "--record {tmp} is a directory; give a file"),
    (["--record", "x.rrd", "--no-record"], "--record x.rrd and --no-record: choose one"),
    (["--no-record", "--serve"], "--serve streams the training's recording: drop --no-record"),
    (["--eval-every", "0"], "--eval-every must be a whole number in 1..10000000000, got 0"),
    (["--curve-layouts", "0"], "--curve-layouts must be a whole number in 1..100000, got 0"),
    (["--serve-port", "0"], "--serve-port must be a whole number in 1..65535, got 0"),
    (["--connect", "nowhere"], "--connect must be a Rerun URL such as rerun+http://127.0.0.1"),
    (["--connect", "rerun+http://127.0.0.1:1/proxy"], "nothing listens at 127.0.0.1:1"),
]


@pytest.mark.parametrize(("args", "message"), LAB_MISTAKES)
def test_a_lab_train_mistake_is_one_line_before_anything_runs(tmp_path, capsys, args, message):
    names = {"file": tmp_path / "a-file", "tmp": tmp_path}
    names["file"].write_text("not a directory")
    out = tmp_path / "lib"
    code, _, err = lab_train(capsys, "--out", str(out), *[a.format(**names) for a in args])
    assert code == 2 and err.count("\n") == 1 and err.startswith("error: "), err
    assert message.format(**names) in err
    assert not out.exists() and not Path("recordings").exists()


def test_lab_train_trains_what_skills_train_does(tmp_path, capsys):
    """Recorded, with an evaluation after the first update and one at the end, as unrecorded."""
    code, out, _ = lab_train(capsys, "--out", str(tmp_path), "--seed", "5", "--eval-every", "5000")
    assert code == 0 and f"wrote {tmp_path / 'purple_circle.safetensors'}\n" in out
    assert series(RECORDING, "/train/greedy_success")[0].tolist() == [10016, 10048]
    by_lab = skills.load(tmp_path / "purple_circle")
    settings = skills.TrainSettings(steps=10048, seed=5)
    direct = skills.train(make_env("purple_circle", 100), settings, progress=False).network
    assert all(
        torch.equal(v, direct.state_dict()[k]) for k, v in by_lab.network.state_dict().items()
    )
    assert by_lab.metadata["training"]["settings"] == dataclasses.asdict(settings)


def test_lab_train_overwrites_a_skill_only_with_force(tmp_path, capsys):
    assert lab_train(capsys, "--out", str(tmp_path))[0] == 0
    files = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert sorted(files) == ["purple_circle.json", "purple_circle.safetensors"]  # no lock left
    code, _, err = lab_train(capsys, "--out", str(tmp_path), "--record", "new/dir/x.rrd")
    assert code == 2 and "purple_circle.safetensors exists: --force overwrites it" in err
    assert not Path("new").exists()  # nor did the recording's directories stay behind
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == files
    (tmp_path / "purple_circle.safetensors").unlink()  # metadata alone is refused as well
    code, _, err = lab_train(capsys, "--out", str(tmp_path), "--seed", "1")
    assert code == 2 and "purple_circle.json exists: --force overwrites it" in err
    assert lab_train(capsys, "--out", str(tmp_path), "--seed", "1", "--force")[0] == 0
    command = skills.load(tmp_path / "purple_circle").metadata["command"]
    assert "--seed 1" in command and "--force" not in command
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(files)


def test_two_trainings_of_one_skill_do_not_run_at_once(tmp_path, capsys):
    with writing(tmp_path / "purple_circle"):
        code, _, err = lab_train(capsys, "--out", str(tmp_path))
    assert code == 2 and "purple_circle is being written by another process" in err
    assert list(tmp_path.iterdir()) == [] and list(Path.cwd().iterdir()) == []


def test_ctrl_c_stops_lab_train_with_one_line_and_nothing_saved(tmp_path, capsys):
    """A real SIGINT in training; meanwhile the running training holds the skill's lock."""
    lib = tmp_path / "new" / "lib"
    command = [sys.executable, "-m", "lab", "train", "--steps", "1000000", "--out", str(lib)]
    process = subprocess.Popen(
        [*command, "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        lock, deadline = lib / "purple_circle.lock", time.monotonic() + 120
        while process.poll() is None and time.monotonic() < deadline:
            if lock.exists() and lock.read_text().strip() and RECORDING.exists():  # training
                break
            time.sleep(0.05)
        code, _, err = lab_train(capsys, "--out", str(lib))
        assert code == 2 and f"being written by another process (pid {process.pid})" in err, err
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode in STOPPED, out + err
    recorded = f"; the training so far is recorded in {RECORDING}"
    assert out == f"stopped by Ctrl-C: nothing was saved to {lib}{recorded}\n", out
    assert "Traceback" not in err
    assert not (tmp_path / "new").exists()  # the directories it made, empty, are gone too
    assert "--steps 1000000" in recorded_json(RECORDING, "/config")["command"]


def test_ctrl_c_in_the_evaluation_saves_nothing(tmp_path, capsys, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(train_command, "evaluate_skill", interrupted)
    code, out, err = lab_train(capsys, "--out", str(tmp_path / "lib"), "--no-record")
    assert code == 130 and out == f"stopped by Ctrl-C: nothing was saved to {tmp_path / 'lib'}\n"
    assert err == "" and not (tmp_path / "lib").exists()


def test_ctrl_c_while_lab_train_saves_keeps_the_whole_skill(tmp_path, capsys, monkeypatch):
    real_replace = os.replace

    def interrupted_replace(*args):
        os.kill(os.getpid(), signal.SIGINT)
        return real_replace(*args)

    monkeypatch.setattr(os, "replace", interrupted_replace)
    code, out, _ = lab_train(capsys, "--out", str(tmp_path))
    monkeypatch.undo()
    path = tmp_path / "purple_circle.safetensors"
    recorded = f"; the training so far is recorded in {RECORDING}"
    assert code == 130 and out == f"stopped by Ctrl-C after writing {path}{recorded}\n"
    assert skills.load(path).metadata["evaluation"]["layouts"] == 5


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"task": 5}, "unknown task 5"),
        ({"out": 5}, "--out must be a path, got 5"),
        ({"record": None}, "--record must be a path, got None"),
        ({"force": "yes"}, "--force must be true or false, got 'yes'"),
        ({"progress": 1}, "--progress must be true or false, got 1"),
        ({"recording": "no"}, "--recording must be true or false, got 'no'"),
        ({"steps": 2.5e4}, "--steps must be a whole number in 1..10000000000, got 25000.0"),
        ({"tau": "0.05"}, "--tau must be a number in 1e-06..1000000.0, got '0.05'"),
    ],
)
def test_lab_train_settings_of_the_wrong_kind_are_refused(change, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        train_command.TrainSettings(**change)


def series(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """A recorded Scalars series: its env steps and values."""
    batches = [chunk.to_record_batch() for chunk in read_chunks(path, [entity])]
    batches = [b for b in batches if "env_step" in b.schema.names]  # not the static styling
    steps = np.concatenate([b.column("env_step").to_numpy() for b in batches])
    values = np.concatenate([b.column("Scalars:scalars").flatten().to_numpy() for b in batches])
    order = np.argsort(steps, kind="stable")
    return steps[order], values[order]


def cells(batches: list, column: str) -> list:
    """The values of a component column, one per instance, of every row of `batches`."""
    return [value for b in batches for row in b.column(column).to_pylist() for value in row]


def recorded_json(path: Path, entity: str) -> dict:
    """The JSON of a recorded static TextDocument."""
    (chunk,) = read_chunks(path, [entity])
    return json.loads(chunk.to_record_batch().column("TextDocument:text")[0].as_py()[0])


def test_lab_train_records_by_default_and_overwrites_a_recording_only_with_force(tmp_path, capsys):
    code, out, _ = lab_train(capsys, "--out", str(tmp_path / "a"))
    assert code == 0 and f"recording: {RECORDING}\nview it:   lab replay {RECORDING}\n" in out
    before = RECORDING.read_bytes()
    code, _, err = lab_train(capsys, "--out", str(tmp_path / "b"))  # a new skill, the same file
    expected = f"{RECORDING} exists: --force overwrites it, or --record names another file"
    assert code == 2 and expected in err, err
    assert RECORDING.read_bytes() == before and not (tmp_path / "b").exists()
    assert sorted(p.name for p in RECORDING.parent.iterdir()) == [RECORDING.name]  # no lock left
    assert lab_train(capsys, "--out", str(tmp_path / "b"), "--force")[0] == 0
    assert RECORDING.read_bytes() != before
    other = tmp_path / "elsewhere" / "curves.rrd"
    assert lab_train(capsys, "--out", str(tmp_path / "c"), "--record", str(other))[0] == 0
    assert other.stat().st_size > 0
    both = train_command.TrainSettings(task="beige_square|purple_circle")
    assert both.record_path() == Path("recordings/train-purple_circle+beige_square.rrd")


@pytest.mark.parametrize("switch", ["--no-record", "--no-recording"])
def test_lab_train_with_no_record_writes_no_recording(tmp_path, capsys, switch):
    code, out, _ = lab_train(capsys, "--out", str(tmp_path / "lib"), switch)
    assert code == 0 and "recording" not in out
    assert list(Path.cwd().iterdir()) == []
    assert sorted(p.name for p in (tmp_path / "lib").iterdir()) == [
        "purple_circle.json",
        "purple_circle.safetensors",
    ]


def test_the_training_recording_holds_the_curves_and_greedy_episodes(tmp_path, capsys):
    path = tmp_path / "training.rrd"
    args = ("--record", str(path), "--eval-every", "5000", "--curve-layouts", "4")
    assert lab_train(capsys, "--out", str(tmp_path / "lib"), "--seed", "2", *args)[0] == 0
    skill = skills.load(tmp_path / "lib" / "purple_circle")
    for name in SERIES:
        steps, values = series(path, f"/train/{name}")
        assert len(steps) >= 2 and steps.max() == 10048 and np.isfinite(values).all(), name
    success = series(path, "/train/greedy_success")[1]
    assert ((success >= 0) & (success <= 1)).all()
    assert (series(path, "/train/epsilon")[1] < 1).all()

    frames = [c.to_record_batch() for c in read_chunks(path, ["/train/episode/frame"])]
    formats = cells(frames, "Image:format")
    buffers = [np.asarray(x, dtype=np.uint8) for x in cells(frames, "Image:buffer")]
    steps = np.concatenate([b.column("step").to_numpy() for b in frames])
    env_steps = np.concatenate([b.column("env_step").to_numpy() for b in frames])
    assert len(buffers) >= 2 and sorted(steps.tolist()) == list(range(len(buffers)))
    assert set(env_steps.tolist()) == {10016, 10048}  # one episode at each evaluation
    assert all((f["width"], f["height"]) == FRAME_SHAPE[:2] for f in formats)
    images = [b.reshape(FRAME_SHAPE) for b in buffers]  # 84 x 84 x 3 each
    first_held_out = random_layouts(np.random.default_rng(10**6 + 2), 1)  # seed 2's
    assert np.array_equal(images[int(np.argmin(steps))], draw_layouts(first_held_out)[0])
    actions = read_chunks(path, ["/train/episode/action"])
    assert sum(c.to_record_batch().num_rows for c in actions) == len(images)

    config = recorded_json(path, "/config")
    assert config["command"] == skill.metadata["command"]
    assert config["hyperparameters"] == skill.metadata["training"]["settings"]
    assert recorded_json(path, "/evaluation") == skill.metadata["evaluation"]
    (store,) = RrdReader(path).recordings()
    assert store.application_id == "composition-lab-train"
    assert store.recording_id.startswith("train-purple_circle-")
    blueprint = RrdReader(path).stream(store=RrdReader(path).blueprints()[0])
    batches = [chunk.to_record_batch() for chunk in blueprint.collect().stream()]
    views = cells(
        [b for b in batches if "ViewBlueprint:display_name" in b.schema.names],
        "ViewBlueprint:display_name",
    )
    for view in ("return", "greedy success", "TD loss", "epsilon", "steps per second", "episode"):
        assert any(view in name for name in views), (view, views)
    assert path.stat().st_size < 500_000


def test_evaluating_and_recording_during_training_leave_the_weights_as_they_were(tmp_path):
    """Evaluations between updates, on the lab's held-out layouts with their episodes recorded,
    train the same weights as none; the network they see is the online one."""
    settings = short_settings(seed=7)
    task = "purple_circle"
    plain = skills.train(make_env(task, 50), settings, progress=False).network.state_dict()
    layouts = random_layouts(np.random.default_rng(1), 3)
    seen = []
    with TrainingRecording(tmp_path / "t.rrd", task, {}) as recording:
        evaluate = train_command.held_out_curves(recording, task, settings, layouts)

        def watched(step, q):
            seen.append((step, q(draw_layouts(layouts))))
            torch.rand(3)  # torch's global generator is not training's
            return evaluate(step, q)

        skill = skills.train(
            make_env(task, 50),
            settings,
            progress=False,
            log=recording.log,
            evaluate=watched,
            evaluate_every=160,
        )
    watched_weights = skill.network.state_dict()
    assert all(torch.equal(plain[k], watched_weights[k]) for k in plain)
    steps = [step for step, _ in seen]
    assert len(steps) >= 5 and steps[0] >= 1000 and steps[-1] == 2000  # between updates, last
    final = skill.q(draw_layouts(layouts)).numpy()
    assert np.array_equal(seen[-1][1], final) and not np.array_equal(seen[0][1], final)
    assert series(tmp_path / "t.rrd", "/train/greedy_success")[0].tolist() == steps


def test_a_greedy_episode_with_no_pickup_after_loop_steps_never_picks_up():
    """Why the evaluations during training may stop at CURVE_STEPS (100), not 1000."""
    assert train_command.CURVE_STEPS >= LOOP_STEPS
    torch.manual_seed(0)
    network = skills.CellQNetwork()
    skill = skills.Skill(network, {"task": "purple_circle", "tau": 0.05, "gamma": 1.0})
    layouts = random_layouts(np.random.default_rng(3), 30)
    q = lambda f: skill.q(f).numpy()  # noqa: E731
    _, _, short = play_greedy(q, layouts, "purple_circle", max_steps=LOOP_STEPS)
    _, _, long = play_greedy(q, layouts, "purple_circle", max_steps=400)
    assert np.array_equal(short, long) and (short < 0).any()  # a random network loops somewhere


def test_lab_train_streams_to_a_viewer_what_it_records(rerun_env, tmp_path, capsys):
    (port,), received = free_ports(1), tmp_path / "received.rrd"
    server = receiver(rerun_env, port, received)
    try:
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        code, _, err = lab_train(capsys, "--out", str(tmp_path / "lib"), "--connect", url)
        assert code == 0, err
    finally:
        server.send_signal(signal.SIGINT)
        server.wait(timeout=30)
    entities = [{c.entity_path for c in read_chunks(path)} for path in (received, RECORDING)]
    assert entities[0] == entities[1] and "/train/episode/frame" in entities[0]
    for name in ("greedy_success", "loss"):
        streamed, written = series(received, f"/train/{name}"), series(RECORDING, f"/train/{name}")
        assert all(np.array_equal(a, b) for a, b in zip(streamed, written, strict=True))
    assert "--connect" not in skills.load(tmp_path / "lib" / "purple_circle").metadata["command"]
