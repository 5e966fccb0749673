"""The skill library on disk: safetensors + JSON, checked on load; the Q-network's contract."""

import hashlib
import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
import torch
from safetensors.torch import save as save_tensors

import skills
from lab.env.game import FREE_INDEX, OBJECTS, draw_layouts, random_layouts, task_rewards
from lab.env.vector import CollectVectorEnv
from lab.oracle.evaluate import play_greedy
from lab.oracle.exact import shortest_path_values
from skills.network import Architecture, CellQNetwork

FRAMES = draw_layouts(random_layouts(np.random.default_rng(0), 6))


def make_skill(
    task: str = "purple_circle", tau: float = 0.05, seed: int = 0, gamma: float = 1.0
) -> skills.Skill:
    torch.manual_seed(seed)
    return skills.Skill(CellQNetwork(), {"task": task, "tau": tau, "gamma": gamma})


def test_save_and_load_give_the_same_q_values(tmp_path):
    skill = make_skill()
    path = skills.save(skill, tmp_path / "purple_circle")
    assert path.name == "purple_circle.safetensors" and (tmp_path / "purple_circle.json").exists()
    for name in ("purple_circle", "purple_circle.safetensors", "purple_circle.json"):
        loaded = skills.load(tmp_path / name)
        assert torch.equal(loaded.q(FRAMES), skill.q(FRAMES))
    assert (loaded.task, loaded.tau, loaded.gamma) == ("purple_circle", 0.05, 1.0)
    record = json.loads((tmp_path / "purple_circle.json").read_text())
    assert record["architecture"]["name"] == "CellQNetwork"
    assert record["observation"] == {"shape": [84, 84, 3], "dtype": "uint8"}
    assert len(record["weights_sha256"]) == 64 and "package_version" in record


def test_q_takes_numpy_or_torch_frames_and_refuses_others():
    skill = make_skill()
    q = skill.q(FRAMES)
    assert q.shape == (6, 5) and q.dtype == torch.float32
    assert torch.equal(skill.q(torch.from_numpy(FRAMES)), q)
    with pytest.raises(ValueError, match=r"uint8 \[B, 84, 84, 3\], got torch.float32"):
        skill.q(FRAMES.astype(np.float32))
    with pytest.raises(ValueError, match=r"got torch.uint8 \[84, 84, 3\]"):
        skill.q(FRAMES[0])


def test_q_takes_the_read_only_frames_of_a_copy_free_env_without_a_warning():
    # In a fresh process: torch warns of a read-only array once per process only.
    script = (
        "import torch, skills\n"
        "from lab.env.vector import CollectVectorEnv\n"
        "frames, _ = CollectVectorEnv(6, copy=False).reset(seed=0)\n"
        "assert not frames.flags.writeable\n"
        "skill = skills.load('purple_circle')\n"
        "assert torch.equal(skill.q(frames), skill.q(frames.copy()))\n"
    )
    done = subprocess.run(
        [sys.executable, "-W", "error::UserWarning", "-c", script],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr


def test_a_missing_skill_names_the_shipped_ones(tmp_path):
    with pytest.raises(FileNotFoundError, match="no skill 'red_circle' at tau 0.05: the skills"):
        skills.load("red_circle")
    with pytest.raises(FileNotFoundError, match="no skill 'purple_circle' at tau 0.3: .* none"):
        skills.load("purple_circle", tau=0.3)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        skills.load(tmp_path / "nothing")


def test_corrupt_truncated_or_mismatched_files_are_refused(tmp_path):
    path = skills.save(make_skill(), tmp_path / "purple_circle")
    good = path.read_bytes()
    flipped = bytearray(good)
    flipped[-10] ^= 0xFF
    path.write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match="do not match their metadata"):
        skills.load(path)
    path.write_bytes(good[: len(good) // 2])
    meta = tmp_path / "purple_circle.json"
    record = json.loads(meta.read_text())
    meta.write_text(json.dumps({**record, "weights_sha256": sha256(path.read_bytes())}))
    with pytest.raises(ValueError, match="do not load"):
        skills.load(path)
    path.write_bytes(good)
    wrong = {**record, "architecture": {**record["architecture"], "hidden": 64}}
    meta.write_text(json.dumps(wrong))
    with pytest.raises(ValueError, match="do not load"):
        skills.load(path)
    meta.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        skills.load(path)
    meta.write_text(json.dumps({"task": "purple_circle"}))
    with pytest.raises(ValueError, match="lacks tau, gamma"):
        skills.load(path)


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def replace(key, value):
    return lambda record: {**record, key: value}


def in_architecture(key, value):
    return lambda record: {**record, "architecture": {**record["architecture"], key: value}}


def without(key, inside=None):
    def change(record):
        changed = json.loads(json.dumps(record))
        del (changed[inside] if inside else changed)[key]
        return changed

    return change


MALFORMED = [
    pytest.param("5", "must be a JSON object, got a number", id="a-number"),
    pytest.param("[1, 2]", "must be a JSON object, got an array", id="an-array"),
    pytest.param("null", "must be a JSON object, got null", id="null"),
    pytest.param('"skill"', "must be a JSON object, got a string", id="a-string"),
    pytest.param(b"\xff\xfe\x00\xd8", "not valid JSON", id="not-text"),
    pytest.param("[" * 100_000, "not valid JSON", id="nested-too-deep"),
    *[
        pytest.param(without(key), f"lacks {key}", id=f"no-{key}")
        for key in skills.library.REQUIRED
    ],
    pytest.param(replace("tau", "0.05"), "tau must be a number, got a string", id="tau-text"),
    pytest.param(replace("tau", True), "tau must be a number, got true", id="tau-bool"),
    pytest.param(replace("tau", float("nan")), "tau must be finite and > 0, got nan", id="tau-nan"),
    pytest.param(replace("tau", -0.05), "tau must be finite and > 0, got -0.05", id="tau-neg"),
    pytest.param(replace("gamma", 1.5), r"gamma must be in \(0, 1\], got 1.5", id="gamma-big"),
    pytest.param(replace("gamma", None), "gamma must be a number, got null", id="gamma-null"),
    pytest.param(replace("task", 5), "task must be a string, got a number", id="task-number"),
    pytest.param(replace("task", ""), "task must not be empty", id="task-empty"),
    pytest.param(replace("architecture", 5), "architecture must be an object", id="arch-number"),
    pytest.param(
        in_architecture("dropout", 0.1), "unknown keys dropout: CellQNetwork takes", id="arch-extra"
    ),
    pytest.param(without("hidden", "architecture"), "architecture has no hidden", id="arch-lacks"),
    pytest.param(
        in_architecture("name", "NatureCNN"), "unknown architecture", id="arch-other-network"
    ),
    pytest.param(
        in_architecture("hidden", "128"),
        "architecture hidden must be a whole number in 1..4096, got '128'",
        id="arch-text",
    ),
    pytest.param(in_architecture("hidden", 1.5), "hidden must be a whole number", id="arch-float"),
    pytest.param(in_architecture("margin", -1), "margin must be a whole number", id="arch-neg"),
    pytest.param(in_architecture("channels", [16]), "channels must be 2 whole", id="arch-tuple"),
    pytest.param(in_architecture("frame", 84), "frame must be 3 whole numbers", id="arch-frame"),
    pytest.param(in_architecture("cell", 100), "leaves no whole cell", id="arch-no-cell"),
    pytest.param(
        in_architecture("channels", [4096, 4096]), "parameters, more than", id="arch-huge"
    ),
    pytest.param(replace("observation", 5), "observation must be an object", id="obs-number"),
    pytest.param(
        replace("observation", {"shape": [64, 64, 3], "dtype": "uint8"}),
        "does not match its architecture",
        id="obs-other",
    ),
    pytest.param(replace("weights_sha256", 5), "weights_sha256 must be a string", id="sha-number"),
    pytest.param(replace("weights_sha256", "abc"), "64 hexadecimal digits", id="sha-short"),
    pytest.param(replace("training", 5), "training must be an object, got a number", id="training"),
    pytest.param(replace("command", ["lab"]), "command must be a string", id="command"),
    pytest.param(
        in_architecture("hidden", 64),
        r"do not load: .*size mismatch for board.4.weight",
        id="shapes",
    ),
]


@pytest.mark.parametrize(("change", "message"), MALFORMED)
def test_malformed_metadata_is_refused_naming_the_file(tmp_path, change, message):
    skills.save(make_skill(), tmp_path / "purple_circle")
    meta = tmp_path / "purple_circle.json"
    if callable(change):
        change = json.dumps(change(json.loads(meta.read_text())))
    meta.write_bytes(change if isinstance(change, bytes) else change.encode())
    with pytest.raises(ValueError, match=message) as refused:
        skills.load(tmp_path / "purple_circle")
    said = str(refused.value)
    assert (str(meta) in said or str(meta.with_suffix(".safetensors")) in said) and "\n" not in said


def garbage_weights():
    good = save_tensors({k: v.contiguous() for k, v in make_skill().network.state_dict().items()})
    state = make_skill().network.state_dict()
    as_float64 = {k: v.double().contiguous() for k, v in state.items()}
    with_nan = {k: v.clone().contiguous() for k, v in state.items()}
    with_nan["cells.bias"][0] = float("nan")
    return [
        pytest.param(b"", "header too small", id="empty"),
        pytest.param(b"garbage", "header too small", id="garbage"),
        pytest.param(b"\xff" * 64, "header too large", id="bad-header"),
        pytest.param(good[:8], "do not load", id="only-the-length"),
        pytest.param(good[: len(good) // 2], "do not load", id="truncated"),
        pytest.param(save_tensors({"x": torch.zeros(3)}), "Missing key", id="other-tensors"),
        pytest.param(save_tensors(as_float64), "not finite float32", id="float64"),
        pytest.param(save_tensors(with_nan), "cells.bias not finite float32", id="nan"),
    ]


@pytest.mark.parametrize(("data", "message"), garbage_weights())
def test_garbage_or_truncated_weights_are_refused_naming_the_file(tmp_path, data, message):
    path = skills.save(make_skill(), tmp_path / "purple_circle")
    path.write_bytes(data)
    with pytest.raises(ValueError, match="do not match their metadata") as refused:
        skills.load(path)
    assert str(path) in str(refused.value)
    meta = tmp_path / "purple_circle.json"  # metadata that vouches for the garbage
    meta.write_text(json.dumps({**json.loads(meta.read_text()), "weights_sha256": sha256(data)}))
    with pytest.raises(ValueError, match=message) as refused:
        skills.load(path)
    assert f"skill weights {path} do not load" in str(refused.value)


def test_a_directory_in_place_of_a_file_is_refused(tmp_path):
    path = skills.save(make_skill(), tmp_path / "purple_circle")
    path.unlink()
    path.mkdir()
    with pytest.raises(ValueError, match=f"skill weights {path} cannot be read"):
        skills.load(path)
    with pytest.raises(ValueError, match="it exists and is not a file"):
        skills.save(make_skill(), path)


def test_a_skill_filed_under_another_task_is_refused(tmp_path):
    skills.save(make_skill(), tmp_path / "purple_circle")
    for suffix in (".safetensors", ".json"):
        (tmp_path / f"purple_circle{suffix}").rename(tmp_path / f"beige_square{suffix}")
    message = r"named 'beige_square' but its metadata .* is of task 'purple_circle'"
    with pytest.raises(ValueError, match=message):
        skills.load(tmp_path / "beige_square")
    with pytest.raises(ValueError, match="task 'purple_circle' is saved as purple_circle"):
        skills.save(make_skill(), tmp_path / "beige_square")


@pytest.mark.parametrize(
    ("failing", "at"), [("fsync", 1), ("fsync", 2), ("replace", 1), ("replace", 2)]
)
def test_saving_over_a_skill_never_leaves_metadata_that_does_not_match(
    tmp_path, monkeypatch, failing, at
):
    """Whatever step of `save` fails (a kill stops it at the same points), the metadata on
    disk, if any, is that of the weights beside it, and no temporary is left."""
    old, new = make_skill(seed=0), make_skill(seed=1)
    skills.save(old, tmp_path / "purple_circle")
    real, calls = getattr(os, failing), []

    def fail_at(*args):
        calls.append(args)
        if len(calls) == at:
            raise OSError("disk full")
        return real(*args)

    monkeypatch.setattr(os, failing, fail_at)
    with pytest.raises(OSError, match="disk full"):
        skills.save(new, tmp_path / "purple_circle")
    monkeypatch.undo()
    left = sorted(p.name for p in tmp_path.iterdir())
    if failing == "fsync":  # a temporary was not written: the old skill stands
        assert left == ["purple_circle.json", "purple_circle.safetensors"]
        assert torch.equal(skills.load(tmp_path / "purple_circle").q(FRAMES), old.q(FRAMES))
    else:  # weights without metadata: no skill, rather than a mismatched one
        assert left == ["purple_circle.safetensors"]
        with pytest.raises(FileNotFoundError, match="purple_circle.json does not exist"):
            skills.load(tmp_path / "purple_circle")


def test_ctrl_c_while_saving_waits_until_the_skill_is_whole(tmp_path, monkeypatch):
    skills.save(make_skill(seed=0), tmp_path / "purple_circle")
    new = make_skill(seed=1)
    real_replace = os.replace

    def interrupted_replace(*args):
        os.kill(os.getpid(), signal.SIGINT)
        return real_replace(*args)

    monkeypatch.setattr(os, "replace", interrupted_replace)
    with pytest.raises(KeyboardInterrupt):
        skills.save(new, tmp_path / "purple_circle")
    monkeypatch.undo()
    assert torch.equal(skills.load(tmp_path / "purple_circle").q(FRAMES), new.q(FRAMES))
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "purple_circle.json",
        "purple_circle.safetensors",
    ]


def test_skills_of_different_tau_or_gamma_cannot_be_composed():
    assert skills.check_compatible([make_skill(), make_skill("beige_square")]) == (0.05, 1.0)
    with pytest.raises(ValueError, match=r"purple_circle \(tau 0.05.*beige_square \(tau 0.1"):
        skills.check_compatible([make_skill(), make_skill("beige_square", tau=0.1)])
    other = make_skill("beige_square", gamma=0.9)
    with pytest.raises(ValueError, match=r"gamma 1.0\) and beige_square \(tau 0.05, gamma 0.9\)"):
        skills.compose_skills([make_skill(), other], [0.5, 0.5], FRAMES)


def test_the_network_zero_centres_its_input():
    torch.manual_seed(0)
    net = CellQNetwork()
    frames = torch.from_numpy(FRAMES)
    x = frames.permute(0, 3, 1, 2).float() / 255 - 0.5
    explicit = net.board(net.cells(x[:, :, 2:82, 2:82]))
    torch.testing.assert_close(net(frames), explicit, rtol=1e-5, atol=1e-6)


def test_architectures_round_trip_and_unknown_ones_are_refused():
    a = Architecture(channels=(8, 16), hidden=64)
    assert Architecture.from_dict(json.loads(json.dumps(a.to_dict()))) == a
    assert a.parameters == sum(p.numel() for p in CellQNetwork(a).parameters())
    with pytest.raises(ValueError, match="unknown architecture"):
        Architecture.from_dict({"name": "NatureCNN"})
    with pytest.raises(ValueError, match="hidden must be a whole number in 1..4096, got 0"):
        Architecture(hidden=0)


def test_a_skill_loaded_from_a_path_must_have_the_tau_asked_for(tmp_path):
    skills.save(make_skill(tau=0.1), tmp_path / "purple_circle")
    assert skills.load(tmp_path / "purple_circle", tau=0.1).tau == 0.1
    with pytest.raises(ValueError, match="was trained at tau 0.1, not 0.05"):
        skills.load(tmp_path / "purple_circle", tau=0.05)


def test_the_library_ships_the_six_skills_at_two_taus():
    assert skills.shipped_taus() == [0.05, 0.1]
    for tau in skills.shipped_taus():
        assert skills.shipped(tau) == sorted(OBJECTS)


@pytest.mark.parametrize("tau", [0.05, 0.1])
@pytest.mark.parametrize("name", OBJECTS)
def test_every_shipped_skill_loads_by_task_and_tau_and_meets_its_scores(name, tau):
    skill = skills.load(name, tau=tau)
    assert (skill.task, skill.tau, skill.gamma) == (name, tau, 1.0)
    assert (
        os.path.getsize(skills.library.LIBRARY / f"tau-{tau:g}" / f"{name}.safetensors") <= 2 << 20
    )
    assert skill.metadata["command"].startswith(f"lab train --task {name} ")
    assert f"--tau {tau:g} " in skill.metadata["command"] + " "
    scores = skill.metadata["evaluation"]
    assert scores["success_rate"] >= 0.99 and scores["return_ratio"] >= 0.97
    # Layouts drawn here, not the evaluation's: the greedy policy meets the scores again, within
    # three standard errors of 1,000 layouts (a skill at 99.2% misses 99% on 300 layouts often).
    # No skill looped in its 2,000 evaluation layouts, but loops are rare, not absent: at most
    # one here (beige_square at tau 0.1 loops on one of these), its return left out.
    n = 1000
    layouts = random_layouts(np.random.default_rng([7, OBJECTS.index(name)]), n)
    returns, _, collected = play_greedy(lambda f: skill.q(f).numpy(), layouts, name)
    optimal = shortest_path_values(layouts, task_rewards(name))
    best = optimal[np.arange(n), FREE_INDEX[layouts[:, 0]]]
    ended = collected >= 0
    assert (~ended).sum() <= 1
    assert (collected == OBJECTS.index(name)).mean() >= 0.99 - 3 * np.sqrt(0.99 * 0.01 / n)
    behind = (returns - best)[ended].std() / np.sqrt(ended.sum())
    assert returns[ended].mean() >= 0.97 * best[ended].mean() - 3 * behind


def test_skills_of_different_tau_do_not_compose():
    with pytest.raises(ValueError, match="cannot be composed: Eq. 9 needs one tau"):
        skills.compose_skills(
            [skills.load("purple_circle"), skills.load("beige_square", tau=0.1)], [0.5, 0.5], FRAMES
        )


def test_reading_frames_through_their_tiles_is_the_same_network():
    torch.manual_seed(0)
    net = CellQNetwork()
    for parameter in net.parameters():  # away from the initialisation's small values
        parameter.data.normal_(0.0, 0.1)
    layouts = random_layouts(np.random.default_rng(3), 200)
    layouts[:100, 0] = layouts[:100, 2]  # the agent standing on an object, as mid-game
    frames = net(torch.from_numpy(draw_layouts(layouts)))
    maps = torch.from_numpy(CollectVectorEnv.tile_map(layouts))
    tiles = net.from_tiles(maps, torch.from_numpy(CollectVectorEnv.tiles))
    torch.testing.assert_close(tiles, frames, rtol=1e-5, atol=1e-5)
    upstream = torch.randn_like(frames)  # a gradient that tells cells and samples apart
    grads = []
    for q in (frames, tiles):
        net.zero_grad()
        (q * upstream).sum().backward(retain_graph=True)
        grads.append([p.grad.clone() for p in net.parameters()])
    for by_frames, by_tiles in zip(*grads, strict=True):
        torch.testing.assert_close(by_tiles, by_frames, rtol=1e-4, atol=1e-4)


def test_tiles_that_do_not_fit_the_network_are_refused():
    net = CellQNetwork()
    maps = torch.from_numpy(CollectVectorEnv.tile_map(random_layouts(np.random.default_rng(0), 2)))
    with pytest.raises(ValueError, match=r"tiles \(15, 4, 4, 3\) and maps \(2, 10, 10\) do no"):
        net.from_tiles(maps, torch.zeros((15, 4, 4, 3), dtype=torch.uint8))
