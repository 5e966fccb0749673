"""The skill library on disk: weights in .safetensors (no pickle), metadata in .json beside them.

A skill NAME is the pair NAME.safetensors + NAME.json. `load("purple_circle")` takes a skill
shipped inside this package (`skills/library/`); `load("some/dir/purple_circle")` (with or
without a suffix) takes one from disk. The metadata records the task, tau, gamma, the reward
convention, the observation spec, the architecture, how it was trained (settings, steps, seed,
the command), its evaluation scores, the package version and the weights' SHA-256, which `load`
checks, so corrupt or truncated weights and metadata that do not match them are refused.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from importlib import metadata as package_metadata
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from skills.compose import compose
from skills.network import Architecture, CellQNetwork

LIBRARY = Path(__file__).parent / "library"
"""Where the shipped skills lie."""
REQUIRED = ("task", "tau", "gamma", "architecture", "observation", "weights_sha256")


class Skill:
    """A learned soft Q-function and its metadata."""

    def __init__(self, network: CellQNetwork, metadata: dict[str, Any]) -> None:
        self.network = network.eval()
        architecture = network.architecture
        self.metadata = {
            "architecture": architecture.to_dict(),
            "observation": {"shape": list(architecture.frame), "dtype": "uint8"},
            **metadata,
        }

    @property
    def task(self) -> str:
        return self.metadata["task"]

    @property
    def tau(self) -> float:
        return float(self.metadata["tau"])

    @property
    def gamma(self) -> float:
        return float(self.metadata["gamma"])

    def __repr__(self) -> str:
        return f"Skill(task={self.task!r}, tau={self.tau}, gamma={self.gamma})"

    def q(self, obs: np.ndarray | torch.Tensor) -> torch.Tensor:
        """Q-values [B, actions] of frames uint8 [B, H, W, C] (numpy or torch)."""
        frames = torch.from_numpy(np.ascontiguousarray(obs)) if isinstance(obs, np.ndarray) else obs
        shape = tuple(self.network.architecture.frame)
        if frames.dtype != torch.uint8 or frames.ndim != 4 or tuple(frames.shape[1:]) != shape:
            raise ValueError(
                f"observations must be uint8 [B, {', '.join(map(str, shape))}], "
                f"got {frames.dtype} {list(frames.shape)}"
            )
        with torch.inference_mode():
            return self.network(frames)


def _paths(path: Path) -> tuple[Path, Path]:
    base = path.with_suffix("") if path.suffix in (".safetensors", ".json") else path
    return base.with_name(base.name + ".safetensors"), base.with_name(base.name + ".json")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def save(skill: Skill, path: str | Path) -> Path:
    """Write `skill` as PATH.safetensors and PATH.json; returns the .safetensors path."""
    weights, meta = _paths(Path(path))
    weights.parent.mkdir(parents=True, exist_ok=True)
    tensors = {k: v.contiguous() for k, v in skill.network.state_dict().items()}
    save_file(tensors, weights)
    try:
        version = package_metadata.version("composition-lab")
    except package_metadata.PackageNotFoundError:
        version = "unknown"
    record = {**skill.metadata, "package_version": version, "weights_sha256": _sha256(weights)}
    meta.write_text(json.dumps(record, indent=2) + "\n")
    skill.metadata = record
    return weights


def shipped() -> list[str]:
    """The names of the skills shipped in this package."""
    return sorted(p.stem for p in LIBRARY.glob("*.safetensors"))


def load(name_or_path: str | Path) -> Skill:
    """A shipped skill by name, or a skill from a path (PATH, PATH.safetensors or PATH.json)."""
    given = Path(name_or_path)
    is_name = given.name == str(name_or_path) and not given.suffix
    if is_name and _paths(LIBRARY / given)[0].exists():
        given = LIBRARY / given
    weights, meta = _paths(given)
    if is_name and not weights.exists():
        raise FileNotFoundError(
            f"no skill {str(name_or_path)!r}: shipped skills are {', '.join(shipped()) or 'none'}; "
            f"or give a path to NAME.safetensors"
        )
    for path in (weights, meta):
        if not path.exists():
            raise FileNotFoundError(f"skill file {path} does not exist")
    try:
        record = json.loads(meta.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"skill metadata {meta} is not valid JSON: {error}") from None
    missing = [key for key in REQUIRED if key not in record]
    if missing:
        raise ValueError(f"skill metadata {meta} lacks {', '.join(missing)}")
    if _sha256(weights) != record["weights_sha256"]:
        raise ValueError(f"skill weights {weights} do not match their metadata (corrupt?)")
    network = CellQNetwork(Architecture.from_dict(record["architecture"]))
    try:
        network.load_state_dict(load_file(weights))
    except (SafetensorError, RuntimeError, OSError) as error:
        raise ValueError(f"skill weights {weights} do not load: {error}") from None
    if record["observation"] != {"shape": list(network.architecture.frame), "dtype": "uint8"}:
        raise ValueError(
            f"skill metadata {meta}: observation spec {record['observation']} does not match "
            f"its architecture"
        )
    return Skill(network, record)


def compose_skills(
    skills: Sequence[Skill], w: object, obs: np.ndarray | torch.Tensor
) -> torch.Tensor:
    """Eq. 9 over the skills' Q-values of `obs`: Q_w [B, actions], weights in skill order."""
    tau, _ = check_compatible(skills)
    return compose(torch.stack([skill.q(obs) for skill in skills]), w, tau)


def check_compatible(skills: Sequence[Skill]) -> tuple[float, float]:
    """The common (tau, gamma) of skills to compose by Eq. 9; refuses skills that differ."""
    if not skills:
        raise ValueError("no skills to compose")
    first = skills[0]
    for skill in skills[1:]:
        if (skill.tau, skill.gamma) != (first.tau, first.gamma):
            raise ValueError(
                f"skills {first.task} (tau {first.tau}, gamma {first.gamma}) and {skill.task} "
                f"(tau {skill.tau}, gamma {skill.gamma}) cannot be composed: Eq. 9 needs one tau "
                f"and one gamma"
            )
    return first.tau, first.gamma
