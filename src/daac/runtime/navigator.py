"""The DAAC Navigation network (Fig. 3) without torch: load an exported folder, decide.

from daac.runtime import Navigator
nav = Navigator.load("nav-export")
a = nav.act(scan, (d_g, phi_g))      # scan: the 108 ranges of nav.angles, metres
v, w = nav.velocity(a)               # m/s, rad/s, held for nav.dt seconds
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from daac.errors import DaacInputError, reject_misspelt_keys, unknown_choice
from daac.runtime.bundle import META_FILE, read_bundle
from daac.runtime.decision import Decision
from daac.runtime.ensemble import MeanNet, Network, compile_entry
from daac.runtime.inputs import (
    PHI_G_BOUND,
    finite_number,
    real_floats,
    real_number,
    reject_negative,
)
from daac.runtime.onnx_graph import OrtNetworks
from daac.runtime.rules import RuntimeRule, rule_from_json

BACKENDS = ("auto", "numpy", "onnxruntime")


# How far the redundant angles of a lidar entry (fov, angle_max) may differ from what
# beams, angle_min and angle_increment give: the exporter writes all of them from one
# linspace (they agree to ~1e-15 rad), and 1e-4 rad (0.006 deg) lets a value rounded
# to four decimals pass, while a layout edited in one place only is refused.
ANGLE_TOLERANCE: float = 1e-4  # radians
LIDAR_KEYS = (  # what daac export writes in navigator.json's lidar entry
    "beams",
    "fov",
    "angle_min",
    "angle_max",
    "angle_increment",
    "range_min",
    "range_max",
    "frame",
)
LIDAR_REQUIRED = ("beams", "angle_min", "angle_increment", "range_min", "range_max")
TASK_KEYS = ("c_reach", "robot_radius")  # navigator.json's task entry, each optional


@dataclass(frozen=True)
class LidarLayout:
    """The beams the Avoidance network reads: ``angle_min + i * angle_increment``, i < beams.

    Angles are radians in the robot frame, counter-clockwise, 0 = ahead (beam 0
    is the rightmost, so ``angle_increment`` > 0), all within [-pi, pi].
    ``range_min``/``range_max`` bound what it was trained on. One DaacInputError
    (naming ``lidar.<field>``) for a layout no lidar has: the bridge would build the
    network's scan from it without a word (a zero increment reads every beam as
    range_max; range_min > range_max clips every beam to one value).
    """

    beams: int
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float

    def __post_init__(self) -> None:
        whole = isinstance(self.beams, (int, np.integer)) and not isinstance(self.beams, bool)
        if not whole or self.beams < 1:
            raise DaacInputError(
                f"lidar.beams is {self.beams!r}", field="lidar.beams", expected="a whole number > 0"
            )
        for key in ("angle_min", "angle_increment", "range_min", "range_max"):
            if not math.isfinite(getattr(self, key)):
                raise DaacInputError(
                    f"lidar.{key} is {getattr(self, key)!r}",
                    field=f"lidar.{key}",
                    expected="a finite number",
                )
        if not self.angle_increment > 0:
            raise DaacInputError(
                f"lidar.angle_increment is {self.angle_increment!r}",
                field="lidar.angle_increment",
                expected="a finite angle > 0 rad (beam 0 is the rightmost; "
                "beams x increment spans the field of view)",
            )
        tol = ANGLE_TOLERANCE
        if not -math.pi - tol <= self.angle_min <= math.pi + tol:
            raise DaacInputError(
                f"lidar.angle_min is {self.angle_min!r}",
                field="lidar.angle_min",
                expected="an angle in [-pi, pi] rad, the rightmost beam's",
            )
        if not self.angle_max <= math.pi + tol:
            raise DaacInputError(
                f"{self.beams} beams from lidar.angle_min {self.angle_min:g} by "
                f"{self.angle_increment:g} end at {self.angle_max:g} rad, past pi",
                field="lidar.angle_increment",
                expected="angle_min + (beams - 1) * angle_increment <= pi (at most 360 deg)",
            )
        if not self.range_min >= 0:
            raise DaacInputError(
                f"lidar.range_min is {self.range_min!r}",
                field="lidar.range_min",
                expected="0 <= range_min < range_max, finite metres",
            )
        if not self.range_min < self.range_max:
            raise DaacInputError(
                f"{self.range_min!r} is not below lidar.range_max {self.range_max!r}",
                field="lidar.range_min",
                expected="0 <= range_min < range_max, finite metres",
            )

    @property
    def angles(self) -> np.ndarray:
        return self.angle_min + self.angle_increment * np.arange(self.beams)

    @property
    def angle_max(self) -> float:
        return self.angle_min + self.angle_increment * (self.beams - 1)


def _layout(meta: dict[str, Any], file: Path) -> LidarLayout:
    """navigator.json's ``lidar`` entry, checked (:class:`LidarLayout`): its keys (a typo of
    one is named with the nearest), whole beams, and ``fov`` / ``angle_max``, when given,
    agreeing with the beams they describe; one DaacInputError naming the file."""
    lidar = meta["lidar"]
    expected = ", ".join(LIDAR_REQUIRED)
    if not isinstance(lidar, dict):
        raise DaacInputError(f"lidar is {lidar!r}", file=file, field="lidar", expected=expected)
    reject_misspelt_keys(lidar, LIDAR_KEYS, file=file, prefix="lidar.")
    missing = [k for k in LIDAR_REQUIRED if k not in lidar]
    if missing:
        raise DaacInputError(
            f"lidar entry is incomplete (no {', '.join(missing)})",
            file=file,
            field="lidar",
            expected=expected,
        )
    for key in (*LIDAR_REQUIRED, "fov", "angle_max"):
        if key in lidar and not real_number(lidar[key]):
            raise DaacInputError(
                f"lidar.{key} is {lidar[key]!r}",
                file=file,
                field=f"lidar.{key}",
                expected="a number",
            )
    beams = lidar["beams"]
    if isinstance(beams, float) and beams.is_integer():
        beams = int(beams)  # 108.0: a whole number all the same
    try:
        layout = LidarLayout(
            beams=beams,
            angle_min=float(lidar["angle_min"]),
            angle_increment=float(lidar["angle_increment"]),
            range_min=float(lidar["range_min"]),
            range_max=float(lidar["range_max"]),
        )
    except DaacInputError as exc:
        raise exc.in_file(file) from None
    span = layout.angle_increment * (layout.beams - 1)
    for key, want, what in (
        ("fov", span, "(beams - 1) x angle_increment"),
        ("angle_max", layout.angle_max, "angle_min + (beams - 1) x angle_increment"),
    ):
        if key in lidar and not abs(float(lidar[key]) - want) <= ANGLE_TOLERANCE:
            raise DaacInputError(
                f"lidar.{key} is {lidar[key]!r} but {layout.beams} beams from angle_min "
                f"{layout.angle_min:g} by {layout.angle_increment:g} give {want:.6g}",
                file=file,
                field=f"lidar.{key}",
                expected=f"{key} = {what}; edit them together",
            )
    return layout


def _task(meta: dict[str, Any], file: Path) -> dict[str, Any]:
    """navigator.json's optional ``task`` entry, checked: ``c_reach`` (the bridge's arrival
    radius) and ``robot_radius`` (the shield's disc) are finite lengths > 0 when given; a
    typo of either is named with the nearest key."""
    task = meta.get("task")
    if task is None:
        return {}
    if not isinstance(task, dict):
        raise DaacInputError(
            f"task is {task!r}",
            file=file,
            field="task",
            expected='{"c_reach": m, "robot_radius": m} or absent',
        )
    reject_misspelt_keys(task, TASK_KEYS, file=file, prefix="task.")
    for key in TASK_KEYS:
        v = task.get(key)
        if key in task and not finite_number(v, lo_open=0.0):
            raise DaacInputError(
                f"task.{key} is {v!r}",
                file=file,
                field=f"task.{key}",
                expected="a finite distance > 0 m",
            )
    return dict(task)


class Navigator:
    """Goal + Avoidance networks fused by a rule, on numpy float32.

    Not thread-safe in the sense that one instance should be driven by one
    thread at a time (it keeps no state between calls, but numpy buffers are
    allocated per call).

    Attributes:
        goal_net, avoid_net: the compiled networks (an ensemble is a
            :class:`~daac.runtime.ensemble.MeanNet`: its members' mean, or minimum, Q and V).
        rule: the composition rule.
        d_l: eq. (18) clip of the scan (metres) before the Avoidance network; None = raw.
        lidar: the beam layout the Avoidance network expects.
        actions: (A, 2) table of (v m/s, w rad/s); dt: seconds each is held.
        task: task constants (c_reach, ...), for a driver deciding arrival.
        meta: the whole navigator.json.
    """

    def __init__(
        self,
        goal_net: Network,
        avoid_net: Network,
        rule: RuntimeRule,
        d_l: float | None,
        lidar: LidarLayout,
        actions: np.ndarray,
        dt: float,
        meta: dict[str, Any] | None = None,
        onnx: OrtNetworks | None = None,
    ) -> None:
        self.goal_net, self.avoid_net, self.rule = goal_net, avoid_net, rule
        self.onnx = onnx
        self.backend = "onnxruntime" if onnx is not None else "numpy"
        self.d_l = d_l
        self.lidar = lidar
        self.actions = np.asarray(actions, dtype=np.float64).reshape(-1, 2)
        self.dt = float(dt)
        self.meta = meta or {}
        self.task: dict[str, Any] = dict(self.meta.get("task") or {})
        self._clip = np.float32(d_l if d_l is not None else np.inf)
        self._velocities = [(float(v), float(w)) for v, w in self.actions]
        ex = self.meta.get("exclude_actions") or []  # never picked by eq. (17)
        if not (
            isinstance(ex, list)
            and all(type(i) is int and 0 <= i < len(self.actions) for i in ex)
            and len(set(ex)) == len(ex) < len(self.actions)
        ):
            raise DaacInputError(
                f"exclude_actions is {ex!r}",
                field="exclude_actions",
                expected=f"a list of distinct action indices below {len(self.actions)}, not all",
            )
        self.exclude = [int(i) for i in ex]
        if goal_net.num_actions != len(self.actions) or avoid_net.num_actions != len(self.actions):
            raise DaacInputError(
                f"the networks output {goal_net.num_actions} and {avoid_net.num_actions} "
                f"Q-values but the action table has {len(self.actions)} rows",
                field="actions",
            )
        if avoid_net.input_size != lidar.beams:
            raise DaacInputError(
                f"the avoid network reads {avoid_net.input_size} beams, lidar.beams is "
                f"{lidar.beams}",
                field="lidar.beams",
            )

    @classmethod
    def load(cls, folder: str | Path, backend: str = "auto") -> Navigator:
        """Read a folder written by ``daac export``; one DaacInputError naming what is wrong.

        Args:
            folder: the exported folder.
            backend: ``numpy``; ``onnxruntime`` (needs the package and the
                folder's networks.onnx); ``auto`` (default): onnxruntime when both
                are there -- it is faster (benchmarks/runtime_speed.py) -- else numpy.
        """
        folder = Path(folder)
        if backend not in BACKENDS:
            raise unknown_choice("backend", backend, BACKENDS, field="backend")
        meta, arrays = read_bundle(folder)
        file = folder / META_FILE
        try:
            nets = {
                name: compile_entry(entry, arrays[name], name, str(folder / entry["file"]))
                for name in ("goal", "avoid")
                for entry in [meta["networks"][name]]
            }
            rule = rule_from_json(meta["rule"])
        except DaacInputError as exc:  # an array's error names its file, the rest navigator.json
            raise exc.in_file(file) from None
        _declared(meta, nets, file)
        goal, avoid = nets["goal"], nets["avoid"]
        d_l = meta.get("d_l")
        if d_l is not None and not (real_number(d_l) and d_l > 0):
            raise DaacInputError(f"d_l is {d_l!r}", file=file, field="d_l", expected="> 0 or null")
        actions = np.asarray(meta["actions"], dtype=np.float64)
        onnx = None
        has_onnx = meta.get("onnx") is not None
        if backend == "onnxruntime" and not has_onnx:
            raise DaacInputError(
                "this export has no networks.onnx",
                file=file,
                field="onnx",
                hint="re-export with the onnx package installed, or use backend='numpy'",
            )
        if backend != "numpy" and has_onnx:
            try:
                onnx = OrtNetworks(folder / meta["onnx"]["file"])
            except ImportError:
                if backend == "onnxruntime":
                    raise DaacInputError(
                        "onnxruntime is not installed",
                        field="backend",
                        hint="pip install onnxruntime",
                    ) from None
        try:
            layout = _layout(meta, file)
            _task(meta, file)
            nav = cls(goal, avoid, rule, d_l, layout, actions, meta["dt"], meta, onnx)
        except DaacInputError as exc:  # exclude_actions, the table against the networks
            raise exc.in_file(file) from None
        if onnx is not None:
            _onnx_agrees(nav, folder / meta["onnx"]["file"])
        return nav

    # -- decisions -------------------------------------------------------------------
    @property
    def num_actions(self) -> int:
        return len(self.actions)

    @property
    def avoid_members(self) -> int:
        """How many Avoidance networks V_o and Q_o are the mean (or minimum) of (1: one)."""
        return len(self.avoid_net.members) if isinstance(self.avoid_net, MeanNet) else 1

    def behind_planner(self) -> Navigator:
        """This navigator as it runs on a global planner's path: its rule's c_T is the
        export's ``rule.planner_c_t`` if set (the networks are shared), else ``self``."""
        rule = self.rule.behind_planner()
        if rule is self.rule:
            return self
        out = copy.copy(self)
        out.rule = rule
        return out

    def summary(self) -> str:
        """``rule, backend`` (+ ``avoid: mean of K networks`` or ``min of``, + ``c_T a (b on
        a path)`` when the export has a planner c_T), for a node's start-up log."""
        k = self.avoid_members
        how = self.avoid_net.combine if isinstance(self.avoid_net, MeanNet) else "mean"
        pc = self.rule.planner_c_t if self.rule.name == "daac" else None
        return (
            f"{self.rule.name}, {self.backend}"
            + (f", avoid: {how} of {k} networks" if k > 1 else "")
            + (f", c_T {self.rule.c_t:g} ({pc:g} on a path)" if pc is not None else "")
        )

    def decide(self, scans: npt.ArrayLike, goals: npt.ArrayLike) -> Decision:
        """Decisions for scans (N, beams) in metres and goals (N, 2) = (d_g m, phi_g rad)."""
        scans = real_floats(scans, "scan")
        goals = real_floats(goals, "goal")
        if scans.ndim == 1:
            scans = scans[None]
        if goals.ndim == 1:
            goals = goals[None]
        n = scans.shape[0] if scans.ndim else 1
        if scans.shape != (n, self.lidar.beams) or goals.shape != (n, 2):
            raise DaacInputError(
                f"got scans of shape {scans.shape} and goals of shape {goals.shape}",
                field="scan/goal",
                expected=f"({n}, {self.lidar.beams}) ranges in metres and ({n}, 2) (d_g, phi_g)",
            )
        if not np.isfinite(scans.sum(dtype=np.float64) + goals.sum(dtype=np.float64)):
            raise DaacInputError(
                "scan or goal holds NaN or inf",
                field="scan/goal",
                expected="finite ranges (daac.bridge.ScanAdapter maps a LaserScan's inf/NaN)",
            )
        reject_negative(scans, goals)
        q_g, q_o, v_o = self._networks(np.minimum(scans, self._clip), goals)  # eq. (18)
        v_o64 = v_o.astype(np.float64)
        w_g, w_o = self.rule.weights(v_o64, goals[:, 0].astype(np.float64))
        q = w_g[:, None] * q_g + w_o[:, None] * q_o  # eq. (14), float64
        q[:, self.exclude] = -np.inf
        action = np.argmax(q, axis=1)  # eq. (17)
        lam = np.divide(w_o, w_g, out=np.full_like(w_o, np.inf), where=w_g != 0)
        return Decision(action, lam, v_o64, q_g.astype(np.float64), q_o.astype(np.float64), q)

    def _networks(
        self, scans: np.ndarray, goals: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Q_g, Q_o, V_o) in float32 from clipped scans (N, beams) and goals (N, 2)."""
        if scans.shape[0] == 0:  # no robot: nothing to run (a reshape can't size N = 0)
            a = self.actions.shape[0]
            return (
                np.zeros((0, a), np.float32),
                np.zeros((0, a), np.float32),
                np.zeros(0, np.float32),
            )
        if self.onnx is not None:
            return self.onnx.run(scans, goals)
        q_o, v_o = self.avoid_net.q_and_v(scans)
        q_g, _ = self.goal_net.q_and_v(goals)
        return q_g, q_o, v_o

    def act_batch(self, scans: npt.ArrayLike, goals: npt.ArrayLike) -> np.ndarray:
        """Actions (N,) int64 for N robots."""
        return self.decide(scans, goals).action.astype(np.int64)

    def act(self, scan: npt.ArrayLike, goal: npt.ArrayLike) -> int:
        """The action index for one robot: a scan of ``lidar.beams`` ranges and (d_g, phi_g).

        The same arithmetic as :meth:`decide` (float32 networks, float64
        fusion), with the per-robot rule on Python floats.
        """
        return int(np.argmax(self.q_one(scan, goal)))  # eq. (17)

    def q_one(self, scan: npt.ArrayLike, goal: npt.ArrayLike) -> np.ndarray:
        """The fused Q-values (A,) float64 of one robot (eq. 14), :meth:`act`'s fast path.

        A shield ranks the allowed actions by them (``daac.safety.navigator``).
        """
        scan = real_floats(scan, "scan")
        g = real_floats(goal, "goal")
        if scan.shape != (self.lidar.beams,) or g.shape not in ((2,), (1, 2)):
            return self.decide(scan, g).q[0]  # the batched path explains the error
        d_g, phi_g = float(g.flat[0]), float(g.flat[1])
        if (
            not math.isfinite(float(scan.sum(dtype=np.float64)) + d_g + phi_g)
            or scan.min() < 0
            or d_g < 0
            or abs(phi_g) > PHI_G_BOUND
        ):
            return self.decide(scan, g).q[0]  # the batched path explains the error
        q_g, q_o, v_o = self._networks(
            np.minimum(scan, self._clip)[None], np.array([[d_g, phi_g]], dtype=np.float32)
        )  # eq. (18)
        w_g, w_o = self.rule.lam_one(float(v_o[0]), d_g)
        q = w_g * q_g[0].astype(np.float64) + w_o * q_o[0].astype(np.float64)  # eq. (14)
        q[self.exclude] = -np.inf  # never picked by eq. (17)
        return q

    def velocity(self, action: int) -> tuple[float, float]:
        """(v m/s, w rad/s) of an action index (Table 1 for the shipped networks)."""
        return table_velocity(self._velocities, action)


GOAL_FIELDS = {"fields": ["d_g", "phi_g"], "units": ["m", "rad"]}
"""What navigator.json's ``goal`` says the Goal network reads, in this order (README.md
of an export); other tools trust it, so a different order or unit is refused."""


def _declared(meta: dict[str, Any], nets: dict[str, Network], file: Path) -> None:
    """What navigator.json declares of its networks matches them: each entry's ``kind`` is
    its name, its ``num_actions`` the rows its head computes, and ``goal`` the inputs."""
    for name, net in nets.items():
        entry = meta["networks"][name]
        if entry.get("kind", name) != name:
            raise DaacInputError(
                f"kind is {entry.get('kind')!r}", file=file, field=f"networks.{name}.kind",
                expected=repr(name),
            )  # fmt: skip
        if entry.get("num_actions", net.num_actions) != net.num_actions:
            raise DaacInputError(
                f"num_actions is {entry.get('num_actions')!r}, its head computes"
                f" {net.num_actions}",
                file=file, field=f"networks.{name}.num_actions", expected=str(net.num_actions),
            )  # fmt: skip
    goal = meta["goal"]
    for key, want in GOAL_FIELDS.items():
        if isinstance(goal, dict) and goal.get(key, want) != want:
            raise DaacInputError(
                f"{key} is {goal.get(key)!r}", file=file, field=f"goal.{key}", expected=str(want)
            )


ONNX_PROBES = 16
"""Inputs both backends run at load (:func:`_onnx_agrees`), drawn from a fixed seed."""
ONNX_TOLERANCE = 1e-3
"""How far the graph's float32 Q and V may be from numpy's on them, relative to their size
(the two differ by float rounding, ~1e-6; an edited layer or ``combine`` by far more)."""


def _onnx_agrees(nav: Navigator, path: Path) -> None:
    """Refuse a networks.onnx that computes other values than navigator.json's networks.

    The graph is checked against its own checksum only, so a navigator.json edited after
    export (another ``combine``, a layer taken out) would run one network on onnxruntime
    and another on numpy, with nothing said: both run :data:`ONNX_PROBES` inputs here."""
    rng = np.random.default_rng(0)
    top = float(min(nav._clip, nav.lidar.range_max))  # the scans it reads, clipped (eq. 18)
    scans = rng.uniform(0.0, top, (ONNX_PROBES, nav.lidar.beams)).astype(np.float32)
    goals = np.stack(
        [rng.uniform(0.0, 5.0, ONNX_PROBES), rng.uniform(-np.pi, np.pi, ONNX_PROBES)], axis=1
    ).astype(np.float32)
    graph = nav.onnx.run(scans, goals) if nav.onnx is not None else ()
    q_o, v_o = nav.avoid_net.q_and_v(scans)
    q_g, _ = nav.goal_net.q_and_v(goals)
    for name, got, want in zip(("Q_g", "Q_o", "V_o"), graph, (q_g, q_o, v_o), strict=True):
        gap = float(np.max(np.abs(np.asarray(got, np.float64) - want)))
        if not gap <= ONNX_TOLERANCE * (1.0 + float(np.max(np.abs(want)))):
            raise DaacInputError(
                f"its {name} differs from navigator.json's networks by {gap:.3g} on test inputs",
                file=path,
                expected="the graph daac export wrote beside these networks",
                hint="navigator.json was edited after export: re-export, or backend='numpy'",
            )


def table_velocity(velocities: Sequence[tuple[float, float]], action: int) -> tuple[float, float]:
    """(v, w) of an action index in a table; one error naming the range if it is not in it
    (or not a whole number: int() would turn 1.7 into action 1, True into 1)."""
    whole = isinstance(action, (int, np.integer)) and not isinstance(action, (bool, np.bool_))
    if not whole or not 0 <= int(action) < len(velocities):
        raise DaacInputError(
            f"action {action!r} is " + ("out of range" if whole else "not an action index"),
            field="action",
            expected=f"a whole number in 0 .. {len(velocities) - 1}",
        )
    return velocities[int(action)]
