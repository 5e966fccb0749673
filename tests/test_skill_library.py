"""The skill library on disk: safetensors + JSON, checked on load; the Q-network's contract."""

import json

import numpy as np
import pytest
import torch

import skills
from lab.env.game import draw_layouts, random_layouts
from skills.network import Architecture, CellQNetwork

FRAMES = draw_layouts(random_layouts(np.random.default_rng(0), 6))


def make_skill(task: str = "purple_circle", tau: float = 0.05, seed: int = 0) -> skills.Skill:
    torch.manual_seed(seed)
    return skills.Skill(CellQNetwork(), {"task": task, "tau": tau, "gamma": 1.0})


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


def test_a_missing_skill_names_the_shipped_ones(tmp_path):
    with pytest.raises(FileNotFoundError, match="no skill 'red_circle': shipped skills are"):
        skills.load("red_circle")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        skills.load(tmp_path / "nothing")


def test_corrupt_truncated_or_mismatched_files_are_refused(tmp_path):
    path = skills.save(make_skill(), tmp_path / "s")
    good = path.read_bytes()
    flipped = bytearray(good)
    flipped[-10] ^= 0xFF
    path.write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match="do not match their metadata"):
        skills.load(path)
    path.write_bytes(good[: len(good) // 2])
    meta = tmp_path / "s.json"
    record = json.loads(meta.read_text())
    meta.write_text(json.dumps({**record, "weights_sha256": skills.library._sha256(path)}))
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


def test_skills_of_different_tau_cannot_be_composed():
    assert skills.check_compatible([make_skill(), make_skill("beige_square")]) == (0.05, 1.0)
    with pytest.raises(ValueError, match=r"purple_circle \(tau 0.05.*beige_square \(tau 0.1"):
        skills.check_compatible([make_skill(), make_skill("beige_square", tau=0.1)])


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
    with pytest.raises(ValueError, match="unknown architecture"):
        Architecture.from_dict({"name": "NatureCNN"})
