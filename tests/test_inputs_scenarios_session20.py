"""Session 20: scenario files, map worlds and the eval / bench / plot CLI, as a new user
types them. Each bad input is one ``daac: error:`` line naming the file, the field and
what was expected, never a traceback and never a result that is quietly wrong."""

from __future__ import annotations

from pathlib import Path

import pytest

from _policies import Seeker
from daac.bench import Suite, run_bench
from daac.errors import DaacInputError
from test_inputs_cli import in_process, one_line_error


class Planned(Seeker):
    """A policy that, like ``ROW+planner``, runs on suites with a map only."""

    needs_map = True


def test_bench_planner_row_without_a_map_suite_is_refused(tmp_path: Path) -> None:
    """A +planner row on suites none of which has a map ran nothing and printed a row
    of '-' (exit 0); now one error naming the row and the suites, and no folder."""
    out = tmp_path / "bench"
    with pytest.raises(DaacInputError, match=r"goal\+planner.*open-corner") as err:
        run_bench(
            {"goal+planner": Planned()},
            out,
            suites=[Suite("open-corner", "open-corner", episodes=1)],
            progress=False,
        )
    assert err.value.field == "--policies"
    assert not out.exists()


def test_bench_cli_planner_row_without_a_map_suite(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    res = in_process(
        capsys, "bench", "--suites", "open-corner", "--policies", "goal+planner",
        "--out", str(tmp_path / "b"), "--quiet",
    )  # fmt: skip
    one_line_error(res, "--policies", "goal+planner", "open-corner")
