"""The skill library on disk: weights in .safetensors (no pickle), metadata in .json beside them.

A skill NAME is the pair NAME.safetensors + NAME.json. `load("purple_circle", tau=0.1)` takes a
skill shipped inside this package, found by its task and tau (`skills/library/tau-0.1/`; tau
0.05 when not given); `load("some/dir/purple_circle")` (with or without a suffix) takes one from
disk, and checks its tau if one is given. The metadata records the task, tau, gamma, the reward
convention, the observation spec, the architecture, how it was trained (settings, steps, seed,
the command), its evaluation scores, the package version and the weights' SHA-256, which `load`
checks, so corrupt or truncated weights and metadata that do not match them are refused; so is
malformed metadata, and a skill whose files are not named after its task. `save` writes the two
files so that a metadata file always describes the weights beside it.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import re
import signal
import tempfile
import threading
from collections.abc import Iterator, Sequence
from importlib import metadata as package_metadata
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load as load_tensors
from safetensors.torch import save as save_tensors

from skills.compose import compose
from skills.network import Architecture, CellQNetwork

LIBRARY = Path(__file__).parent / "library"
"""Where the shipped skills lie: a directory per tau, `tau-0.05/purple_circle.safetensors`."""
DEFAULT_TAU = 0.05
"""The tau of a shipped skill loaded by its task alone."""
REQUIRED = ("task", "tau", "gamma", "architecture", "observation", "weights_sha256")
"""The metadata keys every skill has."""
KINDS: dict[str, tuple[type | tuple[type, ...], str]] = {
    "task": (str, "a string"),
    "tau": ((int, float), "a number"),
    "gamma": ((int, float), "a number"),
    "architecture": (dict, "an object"),
    "observation": (dict, "an object"),
    "weights_sha256": (str, "a string"),
    "command": (str, "a string"),
    "env": (dict, "an object"),
    "reward": (dict, "an object"),
    "training": (dict, "an object"),
    "evaluation": (dict, "an object"),
    "package_version": (str, "a string"),
}
"""What each metadata key this package knows must hold, where present."""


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
        """Q-values [B, actions] of frames uint8 [B, H, W, C] (numpy or torch; a read-only
        array, such as a ``copy=False`` env's frames, is copied: torch takes writable ones)."""
        if isinstance(obs, np.ndarray):
            frames = torch.from_numpy(np.require(obs, requirements=("C", "W")))
        else:
            frames = obs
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


def _kind(value: object) -> str:
    """What a JSON value is, in JSON's words."""
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    for kind, name in ((int | float, "a number"), (str, "a string"), (list, "an array")):
        if isinstance(value, kind):
            return name
    return "an object" if isinstance(value, dict) else type(value).__name__


def _problem(key: str, value: object) -> str | None:
    """What is wrong with the metadata entry `key`: `value`, if anything."""
    kind, said = KINDS[key]
    if not isinstance(value, kind) or isinstance(value, bool):
        return f"{key} must be {said}, got {_kind(value)}"
    if key == "tau" and not 0 < value < math.inf:
        return f"tau must be finite and > 0, got {value}"
    if key == "gamma" and not 0 < value <= 1:
        return f"gamma must be in (0, 1], got {value}"
    if key == "task" and not value:
        return "task must not be empty"
    if key == "weights_sha256" and not re.fullmatch("[0-9a-f]{64}", value):
        return f"weights_sha256 must be 64 hexadecimal digits, got {value!r}"
    return None


def check_metadata(record: object, meta: Path) -> dict[str, Any]:
    """`record`, read from the skill metadata file `meta`, if it is well formed; else a
    ValueError naming the file and what is wrong."""
    if not isinstance(record, dict):
        raise ValueError(f"skill metadata {meta} must be a JSON object, got {_kind(record)}")
    missing = [key for key in REQUIRED if key not in record]
    if missing:
        raise ValueError(f"skill metadata {meta} lacks {', '.join(missing)}")
    for key in KINDS:
        problem = _problem(key, record[key]) if key in record else None
        if problem:
            raise ValueError(f"skill metadata {meta}: {problem}")
    return record


def _read(path: Path, what: str) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise FileNotFoundError(f"skill file {path} does not exist") from None
    except OSError as error:
        raise ValueError(f"skill {what} {path} cannot be read: {error.strerror}") from None


def _check_target(path: Path) -> None:
    """ValueError unless a skill file can be written at `path` (its directory made if need be)."""
    if path.exists() and not path.is_file():
        raise ValueError(f"cannot write skill file {path}: it exists and is not a file")
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"cannot write skill file {path}: {parent} is not a directory")


def _write_temporary(beside: Path, data: bytes) -> Path:
    """`data` in a new hidden file in the directory of `beside`, on disk (fsync) when it returns."""
    fd, name = tempfile.mkstemp(prefix=f".{beside.name}.", suffix=".partial", dir=beside.parent)
    try:
        with os.fdopen(fd, "wb") as file:
            file.write(data)
            file.flush()
            os.fsync(file.fileno())
    except BaseException:
        Path(name).unlink(missing_ok=True)
        raise
    return Path(name)


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Run the block to its end through Ctrl-C: a SIGINT that arrives in it goes, once the block
    is done, to the handler that was there before (by default, as a KeyboardInterrupt).

    Outside the main thread, where Python handles no signals, the block just runs.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    arrived: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda number, frame: arrived.append(number))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if arrived:
            if callable(previous):
                previous(signal.SIGINT, None)
            elif previous == signal.SIG_DFL:
                signal.raise_signal(signal.SIGINT)


def save(skill: Skill, path: str | Path) -> Path:
    """Write `skill` as PATH.safetensors and PATH.json; returns the .safetensors path.

    PATH's name must be the skill's task (`load` checks it). Both files are written to
    temporaries beside them first; then any old metadata is removed, the weights renamed into
    place and the metadata last, with Ctrl-C held off meanwhile. So a metadata file always
    describes the weights beside it: a process killed part way leaves the old skill whole, or
    weights without metadata, which `load` refuses.
    """
    weights, meta = _paths(Path(path))
    name = weights.name.removesuffix(".safetensors")
    if name != skill.task:
        raise ValueError(
            f"a skill of task {skill.task!r} is saved as {skill.task}.safetensors, not {weights}"
        )
    for target in (weights, meta):
        _check_target(target)
    data = save_tensors({k: v.contiguous() for k, v in skill.network.state_dict().items()})
    try:
        version = package_metadata.version("composition-lab")
    except package_metadata.PackageNotFoundError:
        version = "unknown"
    digest = hashlib.sha256(data).hexdigest()
    record = {**skill.metadata, "package_version": version, "weights_sha256": digest}
    check_metadata(record, meta)
    text = json.dumps(record, indent=2) + "\n"
    weights.parent.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    try:
        written.append(_write_temporary(weights, data))
        written.append(_write_temporary(meta, text.encode()))
        with deferred_interrupts():
            meta.unlink(missing_ok=True)
            os.replace(written[0], weights)
            os.replace(written[1], meta)
            skill.metadata = record
    finally:
        for temporary in written:
            temporary.unlink(missing_ok=True)
    directory = os.open(weights.parent, os.O_RDONLY)
    try:
        os.fsync(directory)  # the renames themselves on disk
    finally:
        os.close(directory)
    return weights


def shipped_taus() -> list[float]:
    """The taus at which this package ships skills, ascending."""
    return sorted(float(p.name.removeprefix("tau-")) for p in LIBRARY.glob("tau-*") if p.is_dir())


def shipped(tau: float = DEFAULT_TAU) -> list[str]:
    """The tasks of the skills shipped at `tau` (none if it ships none there)."""
    return sorted(p.stem for p in _shipped_directory(tau).glob("*.safetensors"))


def _shipped_directory(tau: float) -> Path:
    return LIBRARY / f"tau-{tau:g}"


def load(name_or_path: str | Path, tau: float | None = None) -> Skill:
    """A shipped skill by task (at `tau`, default `DEFAULT_TAU`), or a skill from a path (PATH,
    PATH.safetensors or PATH.json), whose tau must then be `tau` if that is given.

    Refused with a ValueError naming the file: metadata that is not a JSON object with the
    required keys of the right kinds, an unknown architecture, a task other than the files'
    name, weights whose SHA-256 differs from the metadata's, or that do not load into the
    architecture as finite float32 tensors, or another tau than `tau`. FileNotFoundError if a
    file is missing or no skill of that task is shipped at that tau.
    """
    given = Path(name_or_path)
    is_name = given.name == str(name_or_path) and not given.suffix
    at = DEFAULT_TAU if tau is None else tau
    if is_name and _paths(_shipped_directory(at) / given)[0].exists():
        given = _shipped_directory(at) / given
    weights, meta = _paths(given)
    if is_name and not weights.exists():
        elsewhere = [f"{t:g}" for t in shipped_taus() if str(name_or_path) in shipped(t)]
        also = f"; {name_or_path} is shipped at tau {', '.join(elsewhere)}" if elsewhere else ""
        raise FileNotFoundError(
            f"no skill {str(name_or_path)!r} at tau {at:g}: the skills shipped at tau {at:g} are "
            f"{', '.join(shipped(at)) or 'none'}{also}; or give a path to NAME.safetensors"
        )
    for path in (weights, meta):
        if not path.exists():
            raise FileNotFoundError(f"skill file {path} does not exist")
    text = _read(meta, "metadata")
    try:
        record = json.loads(text)
    except (ValueError, RecursionError) as error:  # JSONDecodeError and UnicodeDecodeError alike
        raise ValueError(f"skill metadata {meta} is not valid JSON: {error}") from None
    check_metadata(record, meta)
    name = weights.name.removesuffix(".safetensors")
    if record["task"] != name:
        raise ValueError(
            f"skill {weights} is named {name!r} but its metadata {meta} is of task "
            f"{record['task']!r}: a skill's files are named after its task"
        )
    try:
        architecture = Architecture.from_dict(record["architecture"])
    except ValueError as error:
        raise ValueError(f"skill metadata {meta}: {error}") from None
    if record["observation"] != {"shape": list(architecture.frame), "dtype": "uint8"}:
        raise ValueError(
            f"skill metadata {meta}: observation spec {record['observation']} does not match "
            f"its architecture"
        )
    data = _read(weights, "weights")
    if hashlib.sha256(data).hexdigest() != record["weights_sha256"]:
        raise ValueError(f"skill weights {weights} do not match their metadata (corrupt?)")
    network = CellQNetwork(architecture)
    try:
        tensors = load_tensors(data)
        odd = [k for k, v in tensors.items() if v.dtype != torch.float32 or not v.isfinite().all()]
        if odd:
            raise ValueError(f"{', '.join(odd)} not finite float32")
        network.load_state_dict(tensors)
    except (SafetensorError, RuntimeError, ValueError) as error:
        said = " ".join(str(error).split())  # torch's message spans lines
        raise ValueError(f"skill weights {weights} do not load: {said}") from None
    if tau is not None and not math.isclose(record["tau"], tau):
        raise ValueError(f"skill {weights} was trained at tau {record['tau']:g}, not {tau:g}")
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
