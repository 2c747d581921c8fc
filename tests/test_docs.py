"""The documentation against the code: cheap guards against drift.

Every ``daac ...`` line of a code block parses with the real argparse parser; every
option of a synopsis (the README's) or of an inline `daac SUB ...` is SUB's; every
repository path the docs name exists (and no link, nor a path such as /work/..., leaves
the repository); every
``daac.*`` name the docs quote (those of docs/equations.md above all) resolves;
docs/scenarios.md lists every built-in scenario; docs/composition.md's setup table holds
each setup's eq. (15)-(18) constants; every subcommand has its row in docs/cli.md; and
each --flag of a quoted benchmarks/X.py line is one X.py takes.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib
import io
import re
import shlex
from collections.abc import Iterator
from pathlib import Path

import pytest

from daac.cli.parser import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
OPTION = re.compile(r"(?<![\w-])--[a-z][\w-]*")
# a synopsis, not a command: [optional], a|b, ..., <x>, $(...)
SYNOPSIS = re.compile(r"[\[\]|<>$]|\.\.\.")
# placeholders the docs write for numbers (--seed S, --episodes N)
PLACEHOLDER = re.compile(r"^[A-Z]$")
REPO_PATH = re.compile(r"(?<![\w./-])((?:benchmarks|src/daac|tests|docs)/[\w./*-]*\w)")


def _code_lines(text: str) -> Iterator[tuple[int, str]]:
    """(line number, stripped line) of fenced and indented code, continuations joined."""
    fenced = False
    held: tuple[int, str] | None = None
    for n, line in enumerate(text.splitlines(), 1):
        if line.lstrip().startswith("```"):
            fenced = not fenced
            continue
        if not (fenced or line.startswith("    ")):
            continue
        part = line.strip()
        held = (held[0], f"{held[1]} {part}") if held else (n, part)
        if held[1].endswith("\\"):
            held = (held[0], held[1][:-1].rstrip())
            continue
        yield held
        held = None


def _command_lines() -> list[tuple[str, str]]:
    out = []
    for doc in DOCS:
        for n, line in _code_lines(doc.read_text()):
            if line.startswith("daac "):
                cmd = re.split(r"\s+#", line)[0].strip()
                out.append((f"{doc.relative_to(ROOT)}:{n}", cmd))
    return out


def _subcommand_options() -> dict[str, set[str]]:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return {
        name: {o for a in sp._actions for o in a.option_strings} for name, sp in sub.choices.items()
    }


COMMANDS = [(where, cmd) for where, cmd in _command_lines() if not SYNOPSIS.search(cmd)]


def test_docs_show_commands() -> None:
    assert len(COMMANDS) > 20, COMMANDS


@pytest.mark.parametrize(("where", "cmd"), COMMANDS, ids=[w for w, _ in COMMANDS])
def test_command_line_in_docs_parses(where: str, cmd: str) -> None:
    argv = ["1" if PLACEHOLDER.match(t) else t for t in shlex.split(cmd)[1:]]
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            build_parser().parse_args(argv)
    except SystemExit:
        pytest.fail(f"{where}: `{cmd}` does not parse: {err.getvalue().strip()}")


def test_synopsis_options_exist() -> None:
    """Each --option of a synopsis line (README's `daac eval ... [--shield]`) is its command's."""
    options = _subcommand_options()
    bad = []
    for doc in DOCS:
        current = None
        for n, line in _code_lines(doc.read_text()):
            if line.startswith("daac "):
                current = line.split()[1]
            elif not (current and line.startswith("[")):
                current = None
                continue
            body = re.split(r"\s+#", line)[0]
            bad += [
                f"{doc.name}:{n}: daac {current} {o}"
                for o in OPTION.findall(body)
                if o not in options.get(current, set())
            ]
    assert not bad, bad


def test_inline_command_options_exist() -> None:
    """Each --option of an inline `daac SUB ...` (prose, not code blocks) is SUB's."""
    options = _subcommand_options()
    bad, seen = [], 0
    for doc in DOCS:
        text = doc.read_text()
        for m in re.finditer(r"`daac ([a-z]+)\b([^`]*)`", text):
            line = text[: m.start()].count("\n") + 1
            if m.group(1) not in options:
                bad.append(f"{doc.name}:{line}: no subcommand {m.group(1)}")
                continue
            for o in OPTION.findall(m.group(2)):
                seen += 1
                if o not in options[m.group(1)]:
                    bad.append(f"{doc.name}:{line}: daac {m.group(1)} {o}")
    assert seen > 100
    assert not bad, bad


def test_repository_paths_in_docs_exist() -> None:
    missing = []
    for doc in DOCS:
        text = doc.read_text()
        for m in REPO_PATH.finditer(text):
            path = m.group(1)
            found = any(ROOT.glob(path)) if "*" in path else (ROOT / path).exists()
            if not found:
                missing.append(f"{doc.name}:{text[: m.start()].count(chr(10)) + 1}: {path}")
        for m in re.finditer(r"(?<![\w./-])(daac/[\w/]+\.py)", text):  # a package path
            if not (ROOT / "src" / m.group(1)).exists():
                missing.append(f"{doc.name}: src/{m.group(1)}")
        for m in re.finditer(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
            if re.match(r"[a-z]+:", m.group(1)):
                continue
            target = (doc.parent / m.group(1)).resolve()
            if not (target.is_relative_to(ROOT) and target.exists()):
                missing.append(f"{doc.name}: link {m.group(1)}")
    assert not missing, missing


# what lives on one machine, not in a clone: the work tree's parents, a shared folder
MACHINE_PATH = re.compile(r"(?<![\w.-])(?:/work/|/root/|\.\./shared\b)")


def test_docs_name_no_path_outside_the_repository() -> None:
    """A user has the repository, not the machine it was written on."""
    found = [
        f"{doc.name}:{n}: {line.strip()}"
        for doc in DOCS
        for n, line in enumerate(doc.read_text().splitlines(), 1)
        if MACHINE_PATH.search(line)
    ]
    assert not found, found


def _resolve(name: str) -> bool:
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ModuleNotFoundError as exc:
            if exc.name and not exc.name.startswith("daac"):
                return True  # an optional dependency (stable_baselines3, rclpy) is missing
            continue
        for attr in parts[i:]:
            if dataclasses.is_dataclass(obj) and attr in {f.name for f in dataclasses.fields(obj)}:
                return True  # a dataclass field (no class attribute without a default)
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def test_equations_table_names_exist() -> None:
    text = (ROOT / "docs" / "equations.md").read_text()
    names = sorted(set(re.findall(r"`(daac\.[\w.]+)`", text)))
    assert len(names) > 20
    assert [n for n in names if not _resolve(n)] == []


def test_daac_names_in_docs_exist() -> None:
    """Every `daac.module.name` the docs name in code quotes is there."""
    missing = []
    for doc in DOCS:
        for name in sorted(set(re.findall(r"`(daac\.[A-Za-z_][\w.]*\w)(?:\(|`)", doc.read_text()))):
            if not _resolve(name):
                missing.append(f"{doc.name}: {name}")
    assert not missing, missing


def test_scenarios_table_lists_every_builtin() -> None:
    from daac.sim.builtin import scenario_names

    text = (ROOT / "docs" / "scenarios.md").read_text()
    rows = set(re.findall(r"^\| `([\w-]+)` \|", text, flags=re.M))
    assert set(scenario_names()) - rows == set()
    assert rows - set(scenario_names()) == set()


def test_composition_setup_table_matches_setups() -> None:
    """docs/composition.md's setup table: one row per setup, its k_D, c_T, d_l, D_g."""
    from daac.eval.setups import SETUPS

    text = (ROOT / "docs" / "composition.md").read_text()
    rows = {}
    for line in text.splitlines():
        m = re.match(r"\| `([\w-]+)`[^|]*\|[^|]*\|(.*)\|\s*$", line)
        if m and m.group(1) in SETUPS:
            cells = [c.strip() for c in m.group(2).split("|")]
            rows[m.group(1)] = [float(re.match(r"[\d.]+", c).group()) for c in cells]  # type: ignore[union-attr]
    assert set(rows) == set(SETUPS)
    for name, setup in SETUPS.items():
        assert rows[name] == [setup.k_d, setup.c_t, setup.d_l, setup.d_close], name


def test_every_subcommand_is_documented() -> None:
    """docs/cli.md's command table has a row per subcommand, and `daac --help` names each."""
    names = set(_subcommand_options())
    text = (ROOT / "docs" / "cli.md").read_text()
    rows = set(re.findall(r"^\| `daac ([a-z]+)", text, flags=re.M))
    assert names - rows == set()
    description = build_parser().description or ""
    assert [n for n in sorted(names) if n not in re.findall(r"[a-z]+", description)] == []


# flags of an earlier version of a script, quoted as history ("since replaced")
HISTORICAL_FLAGS = {("sb3_compare", "--target")}  # docs/PERFORMANCE.md, issue 3's version


def test_benchmark_flags_in_docs_exist() -> None:
    """Each --flag of a quoted `python benchmarks/X.py ...` is in X.py (or a benchmark it
    imports): as "--flag", or as "flag" for flags built from names (default_rule's sets)."""
    bad = []
    for doc in DOCS:
        for m in re.finditer(r"`(?:python )?benchmarks/(\w+)\.py([^`]*)`", doc.read_text()):
            script = ROOT / "benchmarks" / f"{m.group(1)}.py"
            if not script.exists():
                continue  # test_repository_paths_in_docs_exist names it
            source = script.read_text()
            for name in re.findall(r"^\s*(?:from|import) (\w+)", source, flags=re.M):
                if (ROOT / "benchmarks" / f"{name}.py").exists():
                    source += (ROOT / "benchmarks" / f"{name}.py").read_text()
            for flag in OPTION.findall(m.group(2)):
                if (m.group(1), flag) in HISTORICAL_FLAGS:
                    continue
                if not any(
                    f'"{x}"' in source for x in (flag, flag[2:], flag[2:].replace("-", "_"))
                ):
                    bad.append(f"{doc.name}: benchmarks/{m.group(1)}.py {flag}")
    assert not bad, bad
