"""Imports flow one way: every import in src/daac, lazy ones included, follows the layer order.

The order is declared once, here (:data:`LAYERS`); docs/design.md ("Layers")
states the same tiers for readers, and a test below holds the two together.
A package may import its own modules and any package of a lower tier, never
one of its own tier or above. Imports are read from the source (AST), so an
import inside a function or under ``if TYPE_CHECKING:`` counts as much as one
at the top of a file.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "daac"
DESIGN = ROOT / "docs" / "design.md"

# Lowest tier first. Each name is a module or package directly under daac/.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors", "stats"),  # the one input-error type; confidence intervals (math + numpy)
    (
        "_io",
        "_yaml",
        "_json_safe",
        "argtypes",
    ),  # atomic writes; YAML reader; JSON data; CLI numbers
    ("_schema_errors",),  # pydantic errors as DaacInputErrors
    ("sim", "runtime"),  # numpy + numba: worlds, lidar, scenarios; the torch-free Navigator
    ("envs", "records", "bridge", "safety"),  # tasks, Gym API; records; ROS bridge; shield
    ("agents", "compose", "planning"),  # DQN (torch); composition rules; A* on map worlds
    ("baselines",),  # DWA, the end-to-end network (uses agents.networks)
    ("eval", "viz"),  # episode runner, metrics, policy factory; pictures of recordings
    ("bench", "demo", "ros", "sweep", "overrides"),  # applications; daac train configs
    ("cli",),  # the `daac` command (runs the applications)
)
# Imports waiting for a move that is under way; each entry names who removes it.
PENDING: frozenset[tuple[str, str]] = frozenset()
TIER: dict[str, int] = {name: k for k, names in enumerate(LAYERS) for name in names}


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_module(dotted: str) -> bool:
    rel = Path(*dotted.split("."))
    return (SRC.parent / rel).with_suffix(".py").is_file() or (SRC.parent / rel).is_dir()


def _imports(path: Path, source: str | None = None) -> Iterator[tuple[int, str]]:
    """(line, imported module) of every import statement in ``path``, nested ones too.

    ``source`` replaces the file's text (to test the walker itself).
    """
    mod = _module_name(path)
    package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    text = path.read_text() if source is None else source
    for node in ast.walk(ast.parse(text, filename=str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join([*base, *([node.module] if node.module else [])])
            else:
                target = node.module or ""
            # `from daac.envs import _kernel` imports the module daac.envs._kernel.
            subs = [f"{target}.{a.name}" for a in node.names if _is_module(f"{target}.{a.name}")]
            yield from ((node.lineno, t) for t in (subs or [target]))


def _top(dotted: str) -> str | None:
    """The name under daac/ that ``dotted`` belongs to (None: not a daac module or daac itself)."""
    parts = dotted.split(".")
    return parts[1] if parts[0] == "daac" and len(parts) > 1 else None


def _sources() -> list[Path]:
    return sorted(SRC.rglob("*.py"))


def test_every_package_has_a_tier() -> None:
    names = {_top(_module_name(p)) for p in _sources()} - {None}
    missing = sorted(n for n in names if n not in TIER)
    assert not missing, (
        f"daac.{missing[0]} has no layer: add it to LAYERS in tests/test_layers.py"
        " and to the Layers section of docs/design.md"
    )


def _violation(here: str, target: str) -> str | None:
    """Why package ``here`` may not import module ``target``, or None if it may."""
    there = _top(target)
    if there is None or there == here or (here, target) in PENDING:
        return None
    if there not in TIER:
        return f"imports {target}, whose package has no layer"
    if TIER[there] < TIER[here]:
        return None
    how = "its own tier" if TIER[there] == TIER[here] else "a higher tier"
    return f"{here} (tier {TIER[here]}) imports {target} ({how}, {TIER[there]})"


def test_imports_follow_the_layer_order() -> None:
    bad = []
    for path in _sources():
        here = _top(_module_name(path))
        for line, target in _imports(path) if here else ():
            why = _violation(here, target)
            if why:
                bad.append(f"{path.relative_to(ROOT)}:{line}: {why}")
    assert not bad, "imports against the layer order:\n" + "\n".join(bad)


@pytest.mark.parametrize(
    ("here", "target", "allowed"),
    [
        ("eval", "daac.sim.world", True),
        ("eval", "daac.eval.trace", True),
        ("viz", "daac.records", True),
        ("viz", "daac.eval.trace", False),  # a peer
        ("eval", "daac.viz.trajectories", False),
        ("sim", "daac.envs.core", False),
        ("sim", "daac.nowhere", False),
    ],
)
def test_the_order_check_itself(here: str, target: str, allowed: bool) -> None:
    assert (_violation(here, target) is None) is allowed


def test_no_import_cycles_between_modules() -> None:
    """Within a package too: no module imports one that (transitively) imports it back."""
    graph: dict[str, set[str]] = {}
    for path in _sources():
        mod = _module_name(path)
        deps = {t for _, t in _imports(path) if t.startswith("daac.") and t != mod}
        # A package's __init__ may gather its own submodules; a submodule importing
        # a name from its own package is the cycle we look for, so keep those edges.
        graph[mod] = {d for d in deps if _is_module(d) and not (d.startswith(mod + "."))}
    cycles = []
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                cycles.append(" -> ".join([*stack[stack.index(d) :], d]))
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def _design_section(title: str) -> str:
    return DESIGN.read_text().split(f"## {title}\n", 1)[1].split("\n## ", 1)[0]


def test_design_md_states_the_same_layers() -> None:
    """docs/design.md's tier lines (``    N  name, name  ...``) match LAYERS."""
    section = _design_section("Layers")
    rows = re.findall(r"^ {4}(\d+)  +([a-z_]+(?:, [a-z_]+)*)", section, flags=re.MULTILINE)
    stated = tuple(tuple(names.split(", ")) for _, names in rows)
    assert [int(k) for k, _ in rows] == list(range(len(rows)))
    assert stated == LAYERS


def test_design_md_module_map_matches_the_tree() -> None:
    """Every module of src/daac is in docs/design.md's module map, and nothing else is."""
    listed = set(re.findall(r"^ {4}([\w/]+\.py) ", _design_section("Module map"), re.MULTILINE))
    actual = {p.relative_to(SRC).as_posix() for p in _sources() if p.name != "__init__.py"}
    assert not actual - listed, f"add to docs/design.md's module map: {sorted(actual - listed)}"
    assert not listed - actual, f"no such module (docs/design.md): {sorted(listed - actual)}"


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("import daac.eval.runner", ["daac.eval.runner"]),
        ("from daac.envs import _kernel as K", ["daac.envs._kernel"]),
        ("def f():\n    from daac.viz.curves import plot_curves", ["daac.viz.curves"]),
        ("from . import rules", ["daac.compose.rules"]),
        ("from .rules import DAAC", ["daac.compose.rules"]),
    ],
)
def test_the_walker_sees_every_import_form(source: str, expected: list[str]) -> None:
    """Nested and relative imports are found and resolved (as if in daac/compose/composer.py)."""
    here = SRC / "compose" / "composer.py"
    assert [t for _, t in _imports(here, source)] == expected
