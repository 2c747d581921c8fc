"""The ROS 1 node end to end, against a real roscore on loopback (``make test-ros``).

A roscore is started on a free port and stopped by its process id; the daac
simulator runs as a ROS robot (``daac.ros.sim_node``) and the DAAC node
(``daac.ros.ros1``) drives it over real topics. This pytest process is a ROS
node too, which publishes goals and watches /cmd_vel, /scan, /rosout and the
status topics. Skipped when ROS 1 is not installed, unless DAAC_REQUIRE_ROS=1.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from daac.ros._ros1 import DEBIAN_DIST

# looked up without importing rospy: collecting this file must not change sys.path
HAVE_ROS = shutil.which("roscore") is not None and (
    importlib.util.find_spec("rospy") is not None or (DEBIAN_DIST / "rospy").is_dir()
)
pytestmark = [
    pytest.mark.ros,
    pytest.mark.filterwarnings("ignore::DeprecationWarning"),  # rospy's notifyAll
    pytest.mark.skipif(
        not HAVE_ROS and os.environ.get("DAAC_REQUIRE_ROS") != "1",
        reason="ROS 1 not installed (make test-ros installs it)",
    ),
]
HERE = Path(__file__).resolve().parent
C_REACH = 0.3


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stop(proc: subprocess.Popen[bytes], timeout: float = 8.0) -> None:
    """SIGINT to the process group we started, then SIGKILL if it lingers."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(5)
    except ProcessLookupError:
        pass


def _wait(cond: Callable[[], bool], timeout: float, what: str, step: float = 0.05) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return
        time.sleep(step)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


@pytest.fixture(scope="session")
def roscore(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, str]]:
    port = _free_port()
    logs = tmp_path_factory.mktemp("roslog")
    env = {
        **os.environ,
        "ROS_MASTER_URI": f"http://127.0.0.1:{port}",
        "ROS_HOSTNAME": "127.0.0.1",
        "ROS_LOG_DIR": str(logs),
    }
    env.pop("ROS_IP", None)
    os.environ.update({k: env[k] for k in ("ROS_MASTER_URI", "ROS_HOSTNAME", "ROS_LOG_DIR")})
    proc = subprocess.Popen(
        ["roscore", "-p", str(port)],
        env=env,
        stdout=open(logs / "roscore.out", "wb"),  # noqa: SIM115
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    import xmlrpc.client

    def up() -> bool:
        try:
            code, _, _ = xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"]).getSystemState("/t")
            return bool(code == 1)
        except OSError:
            return False

    try:
        _wait(up, 60, "roscore")
        yield env
    finally:
        _stop(proc)


class Observer:
    """This process as a ROS node: records what it hears with receive times."""

    def __init__(self) -> None:
        from daac.ros._ros1 import import_rospy

        rospy = import_rospy()
        from geometry_msgs.msg import PoseStamped, Twist
        from nav_msgs.msg import Path as PathMsg
        from rosgraph_msgs.msg import Log
        from sensor_msgs.msg import LaserScan
        from std_msgs.msg import String

        rospy.init_node("daac_test_observer", anonymous=True, disable_signals=True)
        self.rospy, self.PoseStamped, self.LaserScan = rospy, PoseStamped, LaserScan
        self.PathMsg = PathMsg
        self.lock = threading.Lock()
        self.cmd: list[tuple[float, float, float]] = []
        self.scan_times: list[float] = []
        self.status: list[dict[str, Any]] = []
        self.rosout: list[tuple[int, str, str]] = []
        self.state: dict[str, Any] = {}
        self.poses: list[list[float]] = []
        rospy.Subscriber("/cmd_vel", Twist, self._on_cmd)
        rospy.Subscriber("/scan", LaserScan, lambda m: self.scan_times.append(time.monotonic()))
        self.status_sub = rospy.Subscriber("/daac_navigator/status", String, self._on_status)
        rospy.Subscriber("/rosout_agg", Log, self._on_log)
        rospy.Subscriber("/rosout", Log, self._on_log)
        rospy.Subscriber("/daac_sim/state", String, self._on_state)
        self.goal_pub = rospy.Publisher("/move_base_simple/goal", PoseStamped, queue_size=10)
        self.bad_scan_pub = rospy.Publisher("/scan", LaserScan, queue_size=10)
        self.path_pub = rospy.Publisher("/plan", PathMsg, queue_size=10)

    def _on_cmd(self, m: Any) -> None:
        with self.lock:
            self.cmd.append((time.monotonic(), m.linear.x, m.angular.z))

    def _on_status(self, m: Any) -> None:
        with self.lock:
            self.status.append(json.loads(m.data))

    def _on_log(self, m: Any) -> None:
        with self.lock:
            self.rosout.append((m.level, m.name, m.msg))

    def _on_state(self, m: Any) -> None:
        self.state = json.loads(m.data)
        with self.lock:
            self.poses.append(self.state["pose"])

    def reset(self) -> None:
        with self.lock:
            self.cmd.clear()
            self.scan_times.clear()
            self.status.clear()
            self.rosout.clear()
            self.state = {}
            self.poses.clear()

    def events(self, name: str) -> list[dict[str, Any]]:
        with self.lock:
            return [e for e in self.status if e.get("event") == name]

    def send_path(self, points: list[tuple[float, float]], frame: str, reply: str) -> None:
        """Publish a nav_msgs/Path on /plan (as a global planner does) and wait for the
        DAAC node's ``reply`` event (path accepted / refused) on its status topic."""
        _wait(lambda: self.path_pub.get_num_connections() > 0, 60, "the DAAC node's path topic")
        _wait(lambda: self.status_sub.get_num_connections() > 0, 60, "the DAAC node's status")
        _wait(lambda: bool(self.state), 60, "the simulator's state")
        msg = self.PathMsg()
        msg.header.frame_id = frame
        for x, y in points:
            q = self.PoseStamped()
            q.header.frame_id = frame
            q.pose.position.x, q.pose.position.y, q.pose.orientation.w = x, y, 1.0
            msg.poses.append(q)
        before = len(self.events(reply))
        self.path_pub.publish(msg)
        _wait(lambda: len(self.events(reply)) > before, 20, f"'{reply}'")

    def send_goals(self, goals: list[tuple[float, float]]) -> None:
        _wait(lambda: self.goal_pub.get_num_connections() > 0, 60, "the DAAC node's goal topic")
        # its "goal queued" replies come on the status topic: a reply sent before this node
        # hears the new DAAC node's status publisher is lost (each test starts a new node)
        _wait(lambda: self.status_sub.get_num_connections() > 0, 60, "the DAAC node's status")
        _wait(lambda: bool(self.state), 60, "the simulator's state")
        for gx, gy in goals:
            g = self.PoseStamped()
            g.header.frame_id = "odom"
            g.pose.position.x, g.pose.position.y, g.pose.orientation.w = gx, gy, 1.0
            self.goal_pub.publish(g)
        _wait(lambda: len(self.events("goal queued")) == len(goals), 20, "the goals to queue")


@pytest.fixture(scope="session")
def observer(roscore: dict[str, str]) -> Observer:
    return Observer()


@pytest.fixture(scope="session")
def navigator_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from daac.eval.export import export_navigator
    from daac.eval.factory import setup_named

    return export_navigator(tmp_path_factory.mktemp("nav") / "seek", setup_named("seek"))


@pytest.fixture(scope="session")
def ensemble_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An export whose Avoidance network is the ensemble of avoid-seek and avoid-robust."""
    from daac.agents.ensemble_write import write_ensemble
    from daac.agents.pretrained import weights_path
    from daac.eval.export import export_navigator
    from daac.eval.factory import setup_named

    base = tmp_path_factory.mktemp("ens")
    ens = write_ensemble(
        base / "ens", [weights_path("avoid-seek"), weights_path("avoid-robust")], "avoid"
    )
    return export_navigator(base / "nav", setup_named("seek"), avoid_weights=str(ens))


class Nodes:
    """Processes started for one test, stopped by pid at the end."""

    def __init__(self, env: dict[str, str], logs: Path) -> None:
        self.env, self.logs, self.procs = env, logs, {}  # type: ignore[var-annotated]

    def start(self, name: str, *args: str) -> subprocess.Popen[bytes]:
        proc = subprocess.Popen(
            [sys.executable, *args],
            env=self.env,
            stdout=open(self.logs / f"{name}.log", "wb"),  # noqa: SIM115
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        self.procs[name] = proc
        return proc

    def stop_all(self) -> None:
        for proc in self.procs.values():
            _stop(proc)

    def log(self, name: str) -> str:
        return (self.logs / f"{name}.log").read_text(errors="replace")


@pytest.fixture
def nodes(roscore: dict[str, str], observer: Observer, tmp_path: Path) -> Iterator[Nodes]:
    observer.reset()
    n = Nodes(roscore, tmp_path)
    yield n
    n.stop_all()


def _start_pair(
    nodes: Nodes,
    nav: Path,
    scenario: str,
    seed: int,
    scan: str = "/scan",
    lockstep: bool = False,
    nav_params: tuple[str, ...] = (),
) -> None:
    nodes.start(
        "sim",
        "-m",
        "daac.ros.sim_node",
        "__name:=daac_sim",
        f"_scenario:={scenario}",
        f"_seed:={seed}",
        f"_scan_topic:={scan}",
        f"_lockstep:={str(lockstep).lower()}",
    )
    nodes.start(
        "nav", "-m", "daac.ros.ros1", "__name:=daac_navigator", f"_navigator:={nav}", *nav_params
    )


def _arrive(
    observer: Observer, nodes: Nodes, goals: list[tuple[float, float]], limit: float
) -> None:
    observer.send_goals(goals)
    try:
        _wait(
            lambda: (
                len(observer.events("goal reached")) == len(goals) or observer.state.get("collided")
            ),
            limit,
            f"{len(goals)} goal(s) reached",
            step=0.2,
        )
    finally:
        print(nodes.log("nav")[-3000:])
    assert not observer.state["collided"], observer.state
    reached = [tuple(e["goal"]) for e in observer.events("goal reached")]
    assert reached == goals
    time.sleep(0.6)  # the stop reaches the robot
    x, y, _ = observer.state["pose"]
    assert math.dist((x, y), goals[-1]) <= C_REACH + 0.1
    with observer.lock:
        assert observer.cmd[-1][1:] == (0.0, 0.0)  # stopped at the last goal


# DAAC_ROS_SEEDS=0,1,2 make test-ros: every arrival test over several lidar-noise seeds
SEEDS = [int(s) for s in os.environ.get("DAAC_ROS_SEEDS", "0").split(",")]


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize(
    ("scenario", "goals", "limit"),
    [
        ("open-corner", [(3.5, 3.5)], 150.0),
        ("three-goals", [(4.9, 1.0), (2.1, 4.5), (0.7, 2.3)], 300.0),
    ],
)
def test_drives_the_simulated_robot_to_its_goals(
    nodes: Nodes,
    observer: Observer,
    navigator_dir: Path,
    scenario: str,
    goals: list,
    limit: float,
    seed: int,
) -> None:
    # lockstep: the ROS run repeats the decision loop of `daac eval` (and of test_bridge.py's
    # drive) step for step, so arrival does not hang on timer jitter; the watchdog test below
    # runs the robot in real time
    _start_pair(nodes, navigator_dir, scenario, seed=seed, lockstep=True)
    _arrive(observer, nodes, goals, limit)
    lam = [line for line in nodes.log("nav").splitlines() if "lambda" in line]
    assert lam and "action" in lam[0]  # every decision is logged with lambda and its action


def test_the_shield_with_recovery_actions_drives_open_corner(
    nodes: Nodes, observer: Observer, navigator_dir: Path
) -> None:
    """``_shield:=true _shield_actions:=spin-stop``: the node's parameters reach the bridge
    (the shield may stop and turn in place) and the robot still arrives, without a crash."""
    params = ("_shield:=true", "_shield_actions:=spin-stop")
    _start_pair(nodes, navigator_dir, "open-corner", seed=0, lockstep=True, nav_params=params)
    _arrive(observer, nodes, [(3.5, 3.5)], 150.0)


def test_an_ensemble_export_drives_open_corner(
    nodes: Nodes, observer: Observer, ensemble_dir: Path
) -> None:
    """A folder whose Avoidance network is an ensemble (format version 2): the node says
    so at start-up and drives the robot to the goal."""
    _start_pair(nodes, ensemble_dir, "open-corner", seed=0, lockstep=True)
    _arrive(observer, nodes, [(3.5, 3.5)], 150.0)
    said = [msg for _, _, msg in list(observer.rosout)] + [nodes.log("nav")]
    assert any("avoid: mean of 2 networks" in m for m in said)


def test_follows_a_planners_path_round_the_walls(
    nodes: Nodes, observer: Observer, navigator_dir: Path
) -> None:
    """A nav_msgs/Path on /plan, as move_base or Nav2's planner server publish it: one in
    another frame is refused; one in the odometry's frame is followed to its end, south
    round open-corner's walls, and the robot stops there. (Given the same end as a goal,
    DAAC drives round the walls' other end: through the bridge, lidar seeds 0-2, its
    lowest y was its start's 0.8 m.)"""
    path = [(0.8, 0.8), (0.8, -2.3), (3.5, -2.3), (3.5, 3.5)]
    _start_pair(nodes, navigator_dir, "open-corner", seed=0, lockstep=True)
    observer.send_path(path, "map", "path refused")
    assert observer.events("path refused")[0] == {
        "event": "path refused",
        "frame": "map",
        "expected": "odom",
    }
    observer.send_path(path, "odom", "path accepted")
    accepted = observer.events("path accepted")[0]
    assert accepted["goal"] == [3.5, 3.5] and accepted["points"] == 4
    try:
        _wait(
            lambda: bool(observer.events("goal reached")) or observer.state.get("collided"),
            200.0,
            "the path's end",
            step=0.2,
        )
    finally:
        print(nodes.log("nav")[-3000:])
    assert not observer.state["collided"], observer.state
    reached = observer.events("goal reached")
    assert len(reached) == 1 and reached[0]["goal"] == [3.5, 3.5] and reached[0]["path"] is True
    time.sleep(0.6)  # the stop reaches the robot
    x, y, _ = observer.state["pose"]
    assert math.dist((x, y), (3.5, 3.5)) <= C_REACH + 0.1
    with observer.lock:
        assert observer.cmd[-1][1:] == (0.0, 0.0)
        lowest = min(p[1] for p in observer.poses)
    assert lowest < -1.5, lowest  # below the walls' south end: it went the path's way
    assert any("carrot" in line for line in nodes.log("nav").splitlines())


def test_bad_scan_refused_and_watchdog(
    nodes: Nodes, observer: Observer, navigator_dir: Path
) -> None:
    # the robot's scans go through a relay process, which the test kills later
    _start_pair(nodes, navigator_dir, "open-corner", seed=1, scan="/sim_scan")
    relay = nodes.start("relay", str(HERE / "ros" / "relay.py"), "/sim_scan", "/scan")
    observer.send_goals([(3.5, 3.5)])
    moving = lambda: any(v != 0.0 or w != 0.0 for _, v, w in list(observer.cmd)[-3:])  # noqa: E731
    _wait(moving, 60, "the robot to move")

    # a scan of a 180 deg lidar cannot cover the network's 270 deg: refused, logged, no crash
    bad = observer.LaserScan()
    bad.header.frame_id = "base_scan"
    bad.angle_min, bad.angle_max = -math.pi / 2, math.pi / 2
    bad.angle_increment = math.pi / 179
    bad.range_min, bad.range_max, bad.ranges = 0.1, 4.0, [1.0] * 180
    for _ in range(3):
        observer.bad_scan_pub.publish(bad)
        time.sleep(0.1)
    _wait(lambda: bool(observer.events("scan refused")), 10, "the refusal")
    assert "angle_min/angle_max" in observer.events("scan refused")[0]["error"]
    _wait(
        lambda: any(lvl >= 8 and "scan refused" in msg for lvl, _, msg in list(observer.rosout)),
        10,
        "the error on /rosout",
    )
    time.sleep(1.0)
    assert nodes.procs["nav"].poll() is None  # the node keeps running...
    assert moving()  # ...and driving on the good scans

    # kill the scan publisher: /cmd_vel must read zero within 0.5 s of the last scan
    relay.send_signal(signal.SIGKILL)
    relay.wait(5)
    time.sleep(1.5)
    with observer.lock:
        last_scan = observer.scan_times[-1]
        after = [(t, v, w) for t, v, w in observer.cmd if t > last_scan]
    zero = [t for t, v, w in after if v == 0.0 and w == 0.0]
    assert zero, "no zero velocity after the scan stopped"
    assert zero[0] - last_scan <= 0.5, f"first zero {zero[0] - last_scan:.3f} s after the last scan"
    assert all(v == 0.0 and w == 0.0 for t, v, w in after if t >= zero[0])
    assert observer.events("watchdog")[0]["reason"] == "stale scan"
