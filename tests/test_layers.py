"""The layers of DESIGN.md and the package's conventions, checked on the code itself: what each
package imports, no import cycle, every subcommand's --help, `lab --version`."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import lab
from lab.cli import COMMANDS

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("cli", "commands", "gui", "report", "loop", "record", "oracle", "env")
"""lab's parts, top down: each may import only those below it (and `lab` itself)."""


def modules() -> dict[str, Path]:
    """Every module of the lab, skills and bandits packages, by dotted name."""
    found = {}
    for package in ("lab", "skills", "bandits"):
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def imports(path: Path, known: dict[str, Path]) -> set[str]:
    """The known modules a file imports, anywhere in it (in functions too)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{alias.name}" for alias in node.names]
        found |= {name for name in names if name in known}
    return found


GRAPH = {name: imports(path, modules()) for name, path in modules().items()}


def part(module: str) -> str:
    """A lab module's part (`lab.loop.runs` -> loop); "" for the package itself."""
    return module.split(".")[1] if module.count(".") else ""


def test_skills_never_import_lab_and_bandits_import_neither():
    for module, imported in GRAPH.items():
        if module.startswith("skills"):
            assert not {m for m in imported if m.startswith("lab")}, module
        if module.startswith("bandits"):
            assert not {m for m in imported if m.split(".")[0] in ("lab", "skills")}, module


def test_importing_skills_loads_no_lab():
    code = "import sys, skills; print(sorted(m for m in sys.modules if m.split('.')[0] == 'lab'))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stderr


def test_each_part_of_lab_imports_only_the_parts_below_it():
    for module, imported in GRAPH.items():
        if not module.startswith("lab.") or module == "lab.__main__":
            continue
        for target in imported:
            if target.startswith("lab.") and part(target) != part(module):
                below = LAYERS[LAYERS.index(part(module)) + 1 :]
                assert part(target) in below, f"{module} imports {target}"


def test_the_import_graph_has_no_cycle():
    state: dict[str, str] = {}

    def visit(module: str, path: tuple[str, ...]) -> None:
        if state.get(module) == "done":
            return
        assert state.get(module) != "open", " -> ".join((*path, module))
        state[module] = "open"
        for target in sorted(GRAPH[module]):
            visit(target, (*path, module))
        state[module] = "done"

    for module in GRAPH:
        visit(module, ())


def test_no_module_is_over_450_lines():
    long = {
        name: n
        for name, path in modules().items()
        if (n := len(path.read_text().splitlines())) > 450
    }
    assert not long


def lab_command(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "lab", *args], capture_output=True, text=True, timeout=120, cwd=ROOT
    )


@pytest.mark.parametrize("command", COMMANDS)
def test_every_subcommand_has_help_that_loads_no_torch(command):
    code = (
        "import sys; from lab.cli import main\n"
        "try:\n"
        f"    main([{command!r}, '--help'])\n"
        "except SystemExit as stop:\n"
        "    heavy = {'torch', 'viser', 'matplotlib'} & {m.split('.')[0] for m in sys.modules}\n"
        "    print('loaded:', sorted(heavy)); raise\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT
    )
    assert result.returncode == 0, result.stderr
    assert f"usage: lab {command}" in result.stdout and "--help" in result.stdout
    assert COMMANDS[command] in " ".join(result.stdout.split())
    loaded = result.stdout.splitlines()[-1]
    assert loaded == ("loaded: ['torch']" if command == "train" else "loaded: []"), loaded


def test_version_is_the_packages():
    result = lab_command("--version")
    assert result.returncode == 0 and result.stdout.strip() == f"lab {lab.__version__}"
    from importlib.metadata import version

    assert version("composition-lab") == lab.__version__


def test_the_commands_default_thread_count_is_the_skills():
    from lab.commands.settings import THREADS
    from skills.threads import DEFAULT_THREADS

    assert THREADS == DEFAULT_THREADS


def test_the_pages_bounds_are_the_commands():
    from lab.commands import settings
    from lab.gui import fields

    assert (fields.MAX_SEED, fields.MAX_ITERATIONS) == (settings.MAX_SEED, settings.MAX_ITERATIONS)
