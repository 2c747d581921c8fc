"""The DAAC navigator as a ROS 1 node (rospy): ``daac-ros1`` or ``python -m daac.ros.ros1``.

Subscribes ``~scan_topic`` (sensor_msgs/LaserScan, default /scan),
``~odom_topic`` (nav_msgs/Odometry, /odom), ``~goal_topic``
(geometry_msgs/PoseStamped, /move_base_simple/goal: rviz's "2D Nav Goal") and
``~path_topic`` (nav_msgs/Path, plan: a global planner's path, followed to its
end with a lookahead carrot, :meth:`daac.bridge.NavBridge.on_path`); publishes
``~cmd_vel_topic`` (geometry_msgs/Twist, /cmd_vel) every ``dt`` (5 Hz) and
``~status_topic`` (std_msgs/String, JSON events: goal queued / refused / reached,
path accepted / refused / cleared / ignored, scan refused, watchdog). Every decision is
logged with its lambda and action (and the carrot, on a path).

Private parameters (``_name:=value`` on the command line, or a launch file):

    navigator      folder written by `daac export` (default: export the shipped
                   default setup, ensemble, once, which needs torch)
    backend        auto | numpy | onnxruntime
    rate           decisions per second (default 1 / the export's dt = 5)
    watchdog_rate  staleness checks per second (20)
    scan_timeout / odom_timeout   seconds (0.35)
    c_reach        metres at which a goal is reached (the export's, 0.3)
    lidar_yaw      the lidar's heading on the robot, radians (0)
    max_invalid    share of beams a scan may lack a reading for (0.25)
    queue_goals    true: goals queue up (Fig. 9); false: a new goal replaces them
    goals          [[x, y], ...] queued at start, in the odometry frame
    goal_frame     frame goals and paths must be in (default: the odometry's frame_id)
    lookahead      metres along a path to the carrot (2, the simulator planner's)
    shield         true: the safety shield (daac.safety) filters every action (false)
    shield_actions with shield: an action set extending the export's whose extra actions
                   only the shield runs (recovery: spin-stop = stop, rotate in place; "")
    scan_topic, odom_topic, goal_topic, path_topic, cmd_vel_topic, status_topic
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import stat
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from daac.bridge import Command, NavBridge, yaw_from_quaternion
from daac.errors import DaacInputError
from daac.ros._ros1 import import_rospy
from daac.ros.shielded import bridge_shield
from daac.runtime import Navigator
from daac.runtime.path import LOOKAHEAD

if TYPE_CHECKING:
    from daac.eval.setups import Setup


def default_navigator() -> Path:
    """Export the shipped default setup once into a cache folder (needs torch).

    The folder's name carries :func:`setup_digest`, so a default whose networks or
    constants changed (new weights shipped under the same setup name, another daac or
    export code) is exported anew instead of the old cache being driven.
    """
    from daac.eval.export import export_navigator
    from daac.eval.setups import DEFAULT_SETUP, setup_named

    setup = setup_named(DEFAULT_SETUP)
    name = f"{CACHE_PREFIX}{DEFAULT_SETUP}-{setup_digest(setup)}"
    out = Path(tempfile.gettempdir()) / name
    with contextlib.suppress(OSError):  # used now: the pruning of another node keeps it
        os.utime(out)
    if not (out / "navigator.json").exists():
        export_navigator(out, setup, setup_name=DEFAULT_SETUP)
        prune_cache(out)
    return out


# The default exports' cache: folders CACHE_PREFIX + setup name + "-" + 12 hex digits
# beside the current one. The newest CACHE_KEEP (by last use) stay, and so does any used
# within CACHE_GRACE seconds (another node may be loading it); write_bundle's leftovers
# (".NAME.tmp-*" / ".NAME.old-*" of a killed export) go once CACHE_STALE seconds old.
CACHE_PREFIX = "daac-navigator-"
CACHE_KEEP = 2
CACHE_GRACE = 3600.0
CACHE_STALE = 86400.0
_CACHED = re.compile(rf"{re.escape(CACHE_PREFIX)}[\w.-]+-[0-9a-f]{{12}}")
_LEFTOVER = re.compile(rf"\.{_CACHED.pattern}\.(tmp|old)-[\w-]+")


def prune_cache(
    current: Path,
    keep: int = CACHE_KEEP,
    grace: float = CACHE_GRACE,
    stale: float = CACHE_STALE,
    now: float | None = None,
) -> list[Path]:
    """Remove the stale default exports beside ``current`` (which is always kept); return them.

    Only this user's real folders (no symlinks) whose names match the cache's count. A
    digest folder must hold navigator.json (an export, not someone's look-alike); it
    stays if it is among the newest ``keep`` by modification time, ``current`` counted
    (``default_navigator`` touches the one it returns), or was used within ``grace``
    seconds. A leftover of a killed export goes once ``stale`` seconds old. Each folder
    is renamed to a hidden name first, then deleted: a reader sees the whole folder or
    none, and of two nodes pruning at once only one moves it (the other's rename fails).
    """
    now = time.time() if now is None else now
    digests: list[tuple[float, Path]] = []
    leftovers: list[Path] = []
    try:
        entries = list(current.parent.iterdir())
    except OSError:
        return []
    for entry in entries:
        if entry.name == current.name:
            continue
        try:
            st = os.lstat(entry)
        except OSError:
            continue
        if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid():
            continue
        if _CACHED.fullmatch(entry.name) and (entry / "navigator.json").is_file():
            digests.append((st.st_mtime, entry))
        elif _LEFTOVER.fullmatch(entry.name) and now - st.st_mtime > stale:
            leftovers.append(entry)
    digests.sort(reverse=True)  # newest first; ``current`` takes one of the keep places
    old = [e for i, (mtime, e) in enumerate(digests) if i >= keep - 1 and now - mtime > grace]
    removed = []
    for entry in old + leftovers:
        doomed = entry.with_name(f".{entry.name}.old-{os.getpid()}-{time.monotonic_ns()}")
        try:
            os.rename(entry, doomed)
        except OSError:
            continue  # gone already (another node pruned it) or not ours to move
        shutil.rmtree(doomed, ignore_errors=True)
        removed.append(entry)
    return removed


# The daac package, and the code that writes an export (relative to it): hashed, since
# a change there leaves __version__ as it was during development.
CODE_ROOT = Path(__file__).resolve().parents[1]
EXPORT_CODE = ("eval/export.py", "runtime")


def setup_digest(setup: Setup) -> str:
    """12 hex digits of SHA-256 over the daac version, the export code's source files
    (:data:`EXPORT_CODE`), the setup's fields and its two networks' JSON files
    (model.json, ensemble.json and the members': they hold the weights' SHA-256), read
    as files (no network is loaded)."""
    import dataclasses
    import hashlib

    from daac import __version__
    from daac.agents.pretrained import resolve_weights

    h = hashlib.sha256(__version__.encode())
    for rel in EXPORT_CODE:
        path = CODE_ROOT / rel
        for f in [path] if path.is_file() else sorted(path.glob("*.py")):
            h.update(f.relative_to(CODE_ROOT).as_posix().encode())
            h.update(f.read_bytes())
    h.update(json.dumps(dataclasses.asdict(setup), sort_keys=True).encode())
    for ref, kind in ((setup.goal_weights, "goal"), (setup.avoid_weights, "avoid")):
        folder = resolve_weights(ref, kind=kind)
        for f in sorted(folder.rglob("*.json")):
            h.update(f.relative_to(folder).as_posix().encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:12]


class Ros1Navigator:
    """Wires a :class:`NavBridge` to rospy subscribers, publishers and timers."""

    def __init__(self) -> None:
        rospy = import_rospy()
        from geometry_msgs.msg import PoseStamped, Twist
        from nav_msgs.msg import Odometry, Path
        from sensor_msgs.msg import LaserScan
        from std_msgs.msg import String

        self.rospy, self.Twist, self.String = rospy, Twist, String
        p = lambda name, default: rospy.get_param("~" + name, default)  # noqa: E731
        folder = p("navigator", "") or str(default_navigator())
        self.nav = Navigator.load(folder, backend=p("backend", "auto"))
        scan_topic = p("scan_topic", "/scan")
        self.bridge = NavBridge(
            self.nav,
            scan_timeout=float(p("scan_timeout", 0.35)),
            odom_timeout=float(p("odom_timeout", 0.35)),
            c_reach=p("c_reach", None),
            yaw_offset=float(p("lidar_yaw", 0.0)),
            max_invalid=float(p("max_invalid", 0.25)),
            queue_goals=bool(p("queue_goals", True)),
            scan_field=scan_topic,
            shield=bridge_shield(self.nav, bool(p("shield", False)), str(p("shield_actions", ""))),
            lookahead=p("lookahead", LOOKAHEAD),  # NavBridge checks it: one clear error
        )
        self.goal_frame: str = p("goal_frame", "")
        self.odom_frame = ""
        for g in p("goals", []) or []:
            self.bridge.add_goal(float(g[0]), float(g[1]))
        self.lock = threading.Lock()
        self.last = Command(0.0, 0.0, "start")
        self.cmd_pub = rospy.Publisher(p("cmd_vel_topic", "/cmd_vel"), Twist, queue_size=1)
        self.status_pub = rospy.Publisher(p("status_topic", "~status"), String, queue_size=20)
        rospy.Subscriber(scan_topic, LaserScan, self.on_scan, queue_size=1)
        rospy.Subscriber(p("odom_topic", "/odom"), Odometry, self.on_odom, queue_size=1)
        rospy.Subscriber(p("goal_topic", "/move_base_simple/goal"), PoseStamped, self.on_goal)
        path_topic = p("path_topic", "plan")
        rospy.Subscriber(path_topic, Path, self.on_path, queue_size=1)
        rate = float(p("rate", 1.0 / self.nav.dt))
        rospy.Timer(rospy.Duration(1.0 / rate), self.on_decide)
        rospy.Timer(rospy.Duration(1.0 / float(p("watchdog_rate", 20.0))), self.on_watchdog)
        rospy.on_shutdown(lambda: self.cmd_pub.publish(Twist()))
        rospy.loginfo(
            f"daac: navigator {folder} ({self.nav.summary()}), "
            f"{rate:g} Hz, scan {scan_topic}, paths {path_topic}, goals queued:"
            f" {len(self.bridge.goals)}"
        )

    # -- callbacks ---------------------------------------------------------------------
    def status(self, event: dict[str, Any]) -> None:
        self.status_pub.publish(self.String(data=json.dumps(event)))

    def on_scan(self, msg: Any) -> None:
        now = self.rospy.get_time()
        try:
            with self.lock:
                self.bridge.on_scan(msg, now)
        except DaacInputError as exc:
            self.rospy.logerr(f"daac: scan refused: {exc}")
            self.status({"event": "scan refused", "error": str(exc), "time": now})

    def on_odom(self, msg: Any) -> None:
        q = msg.pose.pose.orientation
        pos = msg.pose.pose.position
        with self.lock:
            self.odom_frame = msg.header.frame_id
            self.bridge.on_odom(
                pos.x, pos.y, yaw_from_quaternion(q.x, q.y, q.z, q.w), self.rospy.get_time()
            )

    def on_goal(self, msg: Any) -> None:
        p = msg.pose.position
        with self.lock:
            pose_frame = self.goal_frame or self.odom_frame
            reply = self.bridge.on_goal(p.x, p.y, msg.header.frame_id, pose_frame)
        (self.rospy.logerr if reply.refused else self.rospy.loginfo)(reply.log)
        self.status(reply.event)

    def on_path(self, msg: Any) -> None:
        points = [(q.pose.position.x, q.pose.position.y) for q in msg.poses]
        with self.lock:
            pose_frame = self.goal_frame or self.odom_frame
            reply = self.bridge.on_path(points, msg.header.frame_id, pose_frame)
        (self.rospy.logerr if reply.refused else self.rospy.loginfo)(reply.log)
        self.status(reply.event)

    def publish(self, cmd: Command) -> None:
        t = self.Twist()
        t.linear.x, t.angular.z = cmd.v, cmd.w
        self.cmd_pub.publish(t)
        if cmd.reason.startswith("stale") and cmd.reason != self.last.reason:
            self.rospy.logwarn(f"daac: watchdog: {cmd.reason}, velocity zeroed")
            self.status({"event": "watchdog", "reason": cmd.reason, "time": self.rospy.get_time()})
        self.last = cmd

    def on_decide(self, _event: Any = None) -> None:
        now = self.rospy.get_time()
        with self.lock:
            cmd = self.bridge.decide(now)
        self.publish(cmd)
        for e in cmd.events:
            self.rospy.loginfo(f"daac: goal {e['goal']} reached, {e['remaining']} to go")
            self.status(e)
        if cmd.reason == "drive":
            carrot = "" if cmd.carrot is None else " carrot ({:.2f}, {:.2f})".format(*cmd.carrot)
            self.rospy.loginfo(
                f"daac: action {cmd.action} (v {cmd.v:.2f}, w {cmd.w:+.2f}) lambda {cmd.lam:.4g}"
                f" d_g {cmd.d_g:.2f} phi_g {cmd.phi_g:+.2f}{carrot}"
            )
        elif cmd.reason != self.last_reason:
            self.rospy.loginfo(f"daac: stopped: {cmd.reason}")
        self.last_reason = cmd.reason

    last_reason = ""

    def on_watchdog(self, _event: Any = None) -> None:
        now = self.rospy.get_time()
        with self.lock:
            why = self.bridge.stale(now)
        if why is not None and not self.last.is_stop:
            self.publish(Command(0.0, 0.0, why))


def main(argv: list[str] | None = None) -> int:
    """Run the node until shutdown."""
    rospy = import_rospy()
    rospy.init_node("daac_navigator", argv=argv if argv is not None else sys.argv)
    try:
        Ros1Navigator()
    except DaacInputError as exc:
        rospy.logfatal(f"daac: {exc}")
        print(f"daac-ros1: error: {exc}", file=sys.stderr)
        return 2
    rospy.spin()
    return 0


if __name__ == "__main__":
    sys.exit(main())
