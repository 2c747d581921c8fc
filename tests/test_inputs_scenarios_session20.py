"""Session 20: scenario files, map worlds and the eval / bench / plot CLI, as a new user
types them. Each bad input is one ``daac: error:`` line naming the file, the field and
what was expected, never a traceback and never a result that is quietly wrong."""

from __future__ import annotations

from pathlib import Path

import pytest

from _maps import write_map
from _policies import Seeker
from daac.bench import Suite, run_bench
from daac.errors import DaacInputError
from daac.planning import Costmap
from daac.sim.occupancy import builtin_map_path, load_ros_map
from daac.sim.world import Circle, World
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


def test_costmap_over_a_far_obstacle_is_refused_before_allocating(tmp_path: Path) -> None:
    """A map plus a circle 1e5 m away (every coordinate is within the files' +-1e6 m)
    made --planner astar allocate 2e6 x 123 cells: a MemoryError traceback, or an OOM
    kill; now one error naming the planner's grid, before any array is made."""
    from daac.planning.costmap import MAX_COSTMAP_CELLS

    grid = load_ros_map(write_map(tmp_path, ["...", "..."], 0.05, [0.0, 0.0, 0.0]))
    world = World(obstacles=(Circle((1e5, 0.0), 0.1),), grid=grid)
    with pytest.raises(DaacInputError, match="too many to plan on") as err:
        Costmap(world)
    assert err.value.field == "planner"
    assert str(MAX_COSTMAP_CELLS) in str(err.value)


FAR_SCENARIO = """name: far
world:
  map: {map}
  obstacles:
    - circle: {{center: [100000.0, 0.0], radius: 0.1}}
episodes:
  - start: [-2.0, -0.5, 0.0]
    goals: [[-0.5, -1.6]]
max_steps_per_goal: 20
"""


def test_eval_planner_on_a_far_obstacle(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    far = tmp_path / "far.yaml"
    far.write_text(FAR_SCENARIO.format(map=builtin_map_path("turtlebot3_world")))
    res = in_process(
        capsys, "eval", str(far), "--policy", "goal", "--planner", "astar", "--episodes", "1"
    )
    one_line_error(res, "planner", "too many to plan on")


def _run(folder: Path, returns: str = "1.0 2.0 1.5") -> Path:
    """A run folder whose episodes.csv logs ``returns`` (one episode each)."""
    folder.mkdir(parents=True)
    lines = ["episode,return,env_steps,wall_time"]
    lines += [f"{k + 1},{r},{10 * (k + 1)},{0.1 * (k + 1)}" for k, r in enumerate(returns.split())]
    (folder / "episodes.csv").write_text("\n".join(lines) + "\n")
    return folder


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        # a file given as a run: NotADirectoryError traceback in the band's reader
        (("FILE", "GOOD"), ("is a file, not a run folder",)),
        # a NaN return: drawn into the band without a word (one run's plot refused it)
        (("NAN", "GOOD"), ("NaN",)),
        # one run twice: a band of 2 "seeds", each the same run
        (("GOOD", "GOOD/"), ("runs", "given twice")),
        # --out dropped: --each wrote RUN/curve.png for each run
        (("GOOD", "OTHER", "--each"), ("--out",)),
        # --x wall_time ignored: one run's curve is drawn by episode
        (("GOOD", "--x", "wall_time"), ("--x", "wall_time")),
    ],
)
def test_plot_curves_bad_runs_and_idle_options(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    args: tuple[str, ...],
    needles: tuple[str, ...],
) -> None:
    """GOOD and OTHER stand for two runs, NAN for a run logging a NaN return, FILE for a
    plain file."""
    good, other = _run(tmp_path / "good"), _run(tmp_path / "other")
    nan = _run(tmp_path / "nan", "1.0 nan 2.0")
    (tmp_path / "a-file").write_text("")
    where = {"GOOD": str(good), "OTHER": str(other), "NAN": str(nan)}
    where["FILE"] = str(tmp_path / "a-file")
    typed = [where.get(a, a.replace("GOOD", str(good))) for a in args]
    out = tmp_path / "band.png"
    one_line_error(in_process(capsys, "plot", "curves", *typed, "--out", str(out)), *needles)
    assert not out.exists() and not (good / "curve.png").exists()


@pytest.mark.parametrize(
    ("resolution", "origin", "field", "needle"),
    [
        # 384 x 1e308 overflowed: a RuntimeWarning, then "the start is on an occupied cell"
        (1e308, [-10.0, -10.0, 0.0], "resolution", "1e+308"),
        # the map lay at 1e308 m: "the start is outside the map image covering [1e+308, ...]"
        (0.05, [1e308, 1e308, 0.0], "origin", "[1e+308, 1e+308, 0]"),
        (100.0, [0.0, 0.0, 0.0], "resolution", "100"),  # 3 x 2 cells of 100 m: 360 m, fine
    ],
)
def test_map_reaching_past_the_coordinate_bound(
    tmp_path: Path, resolution: float, origin: list[float], field: str, needle: str
) -> None:
    """A map is held to the +-1e6 m bound every scenario coordinate is held to."""
    yaml_path = write_map(tmp_path, ["...", "..."], 0.05, [0.0, 0.0, 0.0])
    text = yaml_path.read_text().replace("resolution: 0.05", f"resolution: {resolution!r}")
    yaml_path.write_text(text.replace("[0.0, 0.0, 0.0]", repr(origin)))
    if resolution == 100.0:
        assert load_ros_map(yaml_path).resolution == 100.0
        return
    with pytest.raises(DaacInputError, match=r"1e\+06 m of \(0, 0\)") as err:
        load_ros_map(yaml_path)
    assert err.value.field == field and err.value.file == str(yaml_path)
    assert needle in str(err.value)


def test_grid_reaching_past_the_coordinate_bound() -> None:
    """OccupancyGrid itself (what every map, trace and API grid passes) holds the bound."""
    import numpy as np

    from daac.sim.occupancy import OccupancyGrid

    with pytest.raises(DaacInputError, match="origin"):
        OccupancyGrid(np.zeros((2, 2), bool), 0.05, (2e6, 0.0, 0.0))


def test_32_bit_integer_map_image_is_refused(tmp_path: Path) -> None:
    """Pillow opens a 32-bit integer image in the 16-bit mode: its 0..254000 values read
    as shades past 255, so nearly every wall cell came out free (795 of 139517 occupied)."""
    import numpy as np
    from PIL import Image

    yaml_path = write_map(tmp_path, ["#.", ".."], 0.05, [0.0, 0.0, 0.0])
    wide = np.array([[0, 254], [254, 254]], dtype=np.int32) * 1000
    Image.fromarray(wide).save(tmp_path / "map.tif")
    yaml_path.write_text(yaml_path.read_text().replace("map.pgm", "map.tif"))
    with pytest.raises(DaacInputError, match="not 16-bit") as err:
        load_ros_map(yaml_path)
    assert err.value.field == "image"
    sixteen = (wide // 1000).astype(np.uint16) * 257  # the same map at 16 bits: read as 8
    Image.fromarray(sixteen).save(tmp_path / "map.png")
    yaml_path.write_text(yaml_path.read_text().replace("map.tif", "map.png"))
    assert load_ros_map(yaml_path).occupied.tolist() == [[False, False], [True, False]]


def _polygon_file(tmp_path: Path, points: list[list[float]]) -> Path:
    path = tmp_path / "poly.yaml"
    path.write_text(
        f"name: poly\nworld:\n  obstacles:\n    - polygon: {{points: {points}}}\n"
        "episodes:\n  - start: [0, 0, 0]\n    goals: [[0, 2]]\n"
    )
    return path


def test_a_long_polygon_outline_loads_in_seconds(tmp_path: Path) -> None:
    """Every edge pair of a polygon was tested in Python: 3000 points took 18 s to load,
    10^4 about 200 s. Only pairs whose boxes overlap are tested now (numpy)."""
    import math
    import time

    from daac.sim.scenario_file import load_scenario_file

    n = 10_000
    ring = [[3 + math.cos(2 * math.pi * k / n), math.sin(2 * math.pi * k / n)] for k in range(n)]
    t0 = time.perf_counter()
    load_scenario_file(_polygon_file(tmp_path, ring))
    assert time.perf_counter() - t0 < 30
    bowtie = [[2.0, 0.0], [3.0, 1.0], [3.0, 0.0], [2.0, 1.0]]
    with pytest.raises(DaacInputError, match="edges 0 and 2 cross or touch"):
        load_scenario_file(_polygon_file(tmp_path, bowtie))


def test_first_crossing_is_the_pairwise_test() -> None:
    """The sweep finds the same first crossing as testing every pair (segments_meet),
    on random polygons, touching and collinear ones included (integer points)."""
    import numpy as np

    from daac.sim.scenario_schema import first_crossing, segments_meet

    def every_pair(xy: np.ndarray) -> tuple[int, int] | None:
        n = len(xy)
        for i in range(n):
            for j in range(i + 2, n - (i == 0)):
                if segments_meet(xy[i], xy[(i + 1) % n], xy[j], xy[(j + 1) % n]):
                    return (i, j)
        return None

    rng = np.random.default_rng(20)
    for t in range(1500):
        n = int(rng.integers(3, 12))
        xy = rng.integers(0, 4, (n, 2)).astype(float) if t % 2 else rng.normal(size=(n, 2))
        assert first_crossing(xy) == every_pair(xy), xy


def test_starts_and_goals_meet_the_obstacles_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Each start and goal was tested against every obstacle in its own pass over them
    (a Python loop a point): 10^4 circles and 50 two-goal episodes took 9 s of a 12.7 s
    load. Now the points meet the obstacles in one pass (and the starts' clearance in
    one more), and an error still names the obstacle a goal is in."""
    from daac.sim.scenario_file import load_scenario_file

    circles = "\n".join(f"    - circle: {{center: [{10 + k}, 5], radius: 0.2}}" for k in range(40))
    episodes = "\n".join(
        f"  - start: [{-5 - 0.1 * k:.1f}, 0, 0]\n    goals: [[-5, 3], [-5, -3]]" for k in range(30)
    )
    path = tmp_path / "many.yaml"
    path.write_text(f"name: many\nworld:\n  obstacles:\n{circles}\nepisodes:\n{episodes}\n")
    calls = []
    real = World.inside_obstacle
    monkeypatch.setattr(World, "inside_obstacle", lambda w, p: calls.append(len(p)) or real(w, p))
    assert len(load_scenario_file(path).episodes) == 30
    assert len(calls) <= 2, calls  # it was 120: 90 points, and again for each of 30 starts
    path.write_text(path.read_text().replace("goals: [[-5, 3], [-5, -3]]", "goals: [[27, 5]]", 1))
    with pytest.raises(DaacInputError, match=r"goals\[0\]: \[27, 5\] is inside obstacle world"):
        load_scenario_file(path)


@pytest.mark.parametrize("policy", ["dwa", "_policies:Seeker"])
def test_eval_weights_with_a_policy_that_loads_none(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, policy: str
) -> None:
    """--weights with dwa or your own policy ran (exit 0) with the folder unread, even a
    folder that does not exist."""
    res = in_process(
        capsys, "eval", "three-goals", "--policy", policy, "--episodes", "1",
        "--weights", str(tmp_path / "no-such-folder"),
    )  # fmt: skip
    one_line_error(res, "--weights", f"--policy {policy} loads no weights")


def test_demo_with_bad_weights_leaves_no_empty_folder(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "demo-out"
    res = in_process(
        capsys, "demo", "--weights", str(tmp_path / "no-such"), "--out", str(out), "--no-gif"
    )
    one_line_error(res, "no-such", "no such weights folder")
    assert not out.exists()


def test_eval_of_a_map_yaml_says_it_is_a_map(capsys: pytest.CaptureFixture[str]) -> None:
    """``daac eval map.yaml`` listed 'image: unknown key' and '7 more problems'."""
    res = in_process(capsys, "eval", str(builtin_map_path("turtlebot3_world")), "--policy", "goal")
    one_line_error(res, "map.yaml", "is a ROS map YAML", "world.map")


def test_eval_json_onto_its_own_scenario_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """``--json`` naming the scenario file replaced it with the results (exit 0)."""
    scenario = tmp_path / "mine.yaml"
    text = (
        "name: mine\nepisodes:\n  - start: [0, 0, 0]\n    goals: [[2, 0]]\nmax_steps_per_goal: 5\n"
    )
    scenario.write_text(text)
    other = tmp_path / "." / "mine.yaml"  # the same file spelt another way
    res = in_process(
        capsys, "eval", str(scenario), "--policy", "goal", "--episodes", "1", "--json", str(other)
    )
    one_line_error(res, "--json", "is the scenario file")
    assert scenario.read_text() == text


def test_plot_out_onto_a_run_log(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """``--out RUN/episodes.csv`` replaced the run's episode log with the picture."""
    run = _run(tmp_path / "run")
    log = (run / "episodes.csv").read_text()
    res = in_process(capsys, "plot", "curves", str(run), "--out", str(run / "episodes.csv"))
    one_line_error(res, "--out", "episode log")
    assert (run / "episodes.csv").read_text() == log


def test_mark_scan_copies_past_the_memory_cap(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """--planner-mark-scan keeps one marked costmap copy a robot (33 bytes a cell): on a
    2000 x 2000 map --batch 64 needed 8 GB (a MemoryError traceback under a 5 GB limit).
    The cap is shrunk here to 1 MB: turtlebot3-tour's 129 x 123 costmap is 0.5 MB a robot."""
    import daac.planning.marking as marking

    monkeypatch.setattr(marking, "MAX_MARK_BYTES", 2**20)
    base = ("eval", "turtlebot3-tour", "--policy", "goal", "--planner", "astar")
    res = in_process(capsys, *base, "--planner-mark-scan", "--episodes", "4", "--batch", "4")
    one_line_error(res, "--planner-mark-scan", "4 robots", "--batch 2 or less")
    res = in_process(capsys, *base, "--planner-mark-scan", "--episodes", "2", "--batch", "2")
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("name", ["", " "])
def test_eval_of_an_empty_scenario_name(capsys: pytest.CaptureFixture[str], name: str) -> None:
    """``daac eval ''`` read the empty name as the folder '.': '.: is not a file'."""
    one_line_error(in_process(capsys, "eval", name, "--policy", "goal"), "unknown scenario")
