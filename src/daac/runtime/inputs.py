"""What the navigators accept as a scan and a goal: real numbers (no strings, booleans
or complex values), no negative range or goal distance, a goal bearing phi_g in
radians within [-pi, pi] (:data:`PHI_G_BOUND`). Shared by the torch-free
``Navigator`` and the torch ``daac.compose.Composer``, so both refuse the same input
with the same error; :func:`finite_number` is the one test of a single constant
(a rule's, or a navigator.json entry's) both paths make."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, TypeGuard

import numpy as np

from daac.errors import DaacInputError, did_you_mean

# |phi_g| beyond which a goal bearing is refused. A bearing wrapped as the envs and
# the bridge wrap it (atan2(sin a, cos a)) is within [-pi, pi], and float32 rounds pi
# up by 9e-8 rad; 1e-3 rad (0.06 deg) of slack is far above that and far below any
# real mistake: an unwrapped angle (up to 2 pi) or degrees (30 for 0.52 rad), which
# the Goal network, trained on (-pi, pi], would answer without complaint.
PHI_G_BOUND: float = math.pi + 1e-3


def real_number(value: object) -> TypeGuard[int | float]:
    """``value`` is a real number: an int or a float (numpy's included), not a boolean,
    which Python counts as an int."""
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


def whole_number(value: object, *, lo: int | None = None) -> TypeGuard[int]:
    """``value`` is a whole number (an int, numpy's included; not a boolean, not a float
    such as 2.5 that ``int()`` would cut), >= ``lo`` if given."""
    return (
        isinstance(value, int | np.integer)
        and not isinstance(value, bool)
        and (lo is None or bool(value >= lo))
    )


def robot_count(num: object) -> int:
    """``num`` of a policy's ``reset(num)`` as an int, or one DaacInputError: a whole
    number >= 0 (-1 was numpy's "negative dimensions", 2.5 a TypeError)."""
    if not whole_number(num, lo=0):
        raise DaacInputError(f"got {num!r}", field="num", expected="a whole number >= 0 of robots")
    return int(num)


def episode_mask(mask: object) -> np.ndarray:
    """The (num,) mask of a policy's ``episode_start(mask)`` as a bool array, or one
    DaacInputError: anything but booleans in one dimension. Slot indices ([2]) cast to
    bool read as a mask ([True]: robot 0 forgot, not robot 2), so they are refused."""
    m = np.asarray(mask)
    if m.ndim != 1 or (m.dtype != np.bool_ and m.size):
        raise DaacInputError(
            f"got {m.dtype} of shape {m.shape}",
            field="mask",
            expected="a (num,) boolean array, True where a robot starts a new episode",
        )
    return m.astype(bool, copy=False)


def finite_number(
    value: object,
    *,
    lo: float | None = None,
    lo_open: float | None = None,
    hi: float | None = None,
) -> TypeGuard[int | float]:
    """``value`` is a finite :func:`real_number`, >= ``lo``, > ``lo_open`` and <= ``hi``
    (those given)."""
    return (
        real_number(value)
        and math.isfinite(value)
        and (lo is None or value >= lo)
        and (lo_open is None or value > lo_open)
        and (hi is None or value <= hi)
    )


# Trained tensors are O(1): the largest |w| shipped (data/weights, members and obs_* buffers
# too) is 6.0. Beyond 1e6 is damage or a hand edit that silently changes behaviour: a finite
# bias of 1e38 absorbs every other float32 term (~7 digits), so all actions tie. One bound
# for both readers: model checkpoints (daac.agents.checkpoint) and navigator folders.
MAX_ABS_WEIGHT = 1e6
_KINDS = {"b": "booleans", "c": "complex values", "U": "strings", "S": "bytes", "O": "objects"}


def real_floats(x: object, what: str, dtype: type[np.floating] = np.float32) -> np.ndarray:
    """``x`` as a float32 (or ``dtype``) array; one DaacInputError if it is not real
    numbers: strings (numpy would parse "1.5"), booleans (1 m / 0 m), complex values
    (numpy would drop the imaginary part), a mapping or None, or a finite value beyond
    float32's range (the cast would make it inf). A torch tensor is read detached, on the CPU."""
    try:
        detach = getattr(x, "detach", None)
        if callable(detach):  # a torch tensor (one that requires grad refuses np.asarray)
            t = detach().cpu()
            if t.dtype.is_floating_point and t.dtype.itemsize == 2:  # bfloat16: no numpy
                t = t.float()  # type; float32 holds any 16-bit float exactly
            x = t.numpy()
        a = np.asarray(x)
        if a.dtype.kind not in "iuf":
            raise TypeError(_KINDS.get(a.dtype.kind, f"{a.dtype} values"))
        with np.errstate(over="raise"):
            return a.astype(dtype)
    except FloatingPointError:
        finite = a[np.isfinite(a)]
        big = float(finite[np.argmax(np.abs(finite))])  # with its sign
        raise DaacInputError(
            f"{what} holds {big:g}, beyond float32's range",
            field=what,
            expected=_expected(what),
        ) from None
    except (TypeError, ValueError) as exc:
        why = str(exc) if len(str(exc)) <= 80 else str(exc)[:77] + "..."
        raise DaacInputError(
            f"{what} is not real numbers ({why})",
            field=what,
            expected=_expected(what),
        ) from None


def _expected(what: str) -> str:
    """What a scan or a goal should hold, for the errors above."""
    return "ranges in metres (beams,)" if what == "scan" else "(d_g m, phi_g rad)"


def reject_negative(scans: np.ndarray, goals: np.ndarray, goal_field: str = "goal") -> None:
    """One DaacInputError naming the first negative range or goal distance, or the first
    bearing phi_g outside [-pi, pi] (:data:`PHI_G_BOUND`: no sensor or odometry gives
    one; the networks would answer it without complaint); ``scans`` (N, beams) and
    ``goals`` (N, 2), finite, as :func:`real_floats` returns them."""
    if scans.size and scans.min() < 0:
        row, beam = (int(i) for i in np.argwhere(scans < 0)[0])
        raise DaacInputError(
            f"scan {row} beam {beam} reads {float(scans[row, beam]):g} m",
            field="scan",
            expected="ranges >= 0 m (daac.bridge.ScanAdapter clips a LaserScan to the lidar's)",
        )
    if goals.size and goals[:, 0].min() < 0:
        row = int(np.argmax(goals[:, 0] < 0))
        raise DaacInputError(
            f"goal {row} has d_g {float(goals[row, 0]):g} m",
            field=goal_field,
            expected="d_g >= 0 m, the distance to the goal",
        )
    if goals.size and np.abs(goals[:, 1]).max() > PHI_G_BOUND:
        row = int(np.argmax(np.abs(goals[:, 1]) > PHI_G_BOUND))
        raise DaacInputError(
            f"goal {row} has phi_g {float(goals[row, 1]):g} rad, outside [-pi, pi]",
            field=goal_field,
            expected="radians; degrees? the bearing in the robot frame, wrapped to (-pi, pi] "
            "as atan2(sin a, cos a) does",
        )


OBS_EXPECTED = "a dict {'scan': (N, beams), 'goal': (N, 2)}, as daac/Navigation-v0 observes"


def observation_fields(obs: object, keys: tuple[str, ...] = ("scan", "goal")) -> tuple[Any, ...]:
    """``obs[key]`` for each of ``keys``, or one DaacInputError: ``obs`` is not a mapping
    (ObstacleAvoidanceEnv's bare scan array was numpy's IndexError) or lacks a key (a
    bare KeyError; a misspelt one names the key it meant)."""
    if not isinstance(obs, Mapping):
        raise DaacInputError(f"got {type(obs).__name__}", field="obs", expected=OBS_EXPECTED)
    for key in keys:
        if key not in obs:
            have = [str(k) for k in obs]
            raise DaacInputError(
                f"has no '{key}' (it has {', '.join(have) or 'no keys'})",
                field="obs",
                expected=OBS_EXPECTED,
                hint=did_you_mean(key, have),
            )
    return tuple(obs[k] for k in keys)


def _batch(name: str, x: object) -> np.ndarray:
    """``x`` as a float32 (N, k) batch with N >= 1 (a single row (k,) is promoted); real
    numbers only (:func:`real_floats`)."""
    a = real_floats(x, name)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[0] == 0 or a.shape[1] == 0:
        raise DaacInputError(
            f"has shape {a.shape}", field=name, expected="a non-empty batch of shape (N, k)"
        )
    return a


def observation_batch(
    scan: object, goal: object, goal_field: str = "goal", beams: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Scans (N, beams) and goals (N, 2) as float32 batches a network may see, or one
    DaacInputError: not real numbers, of shapes that do not pair up (or not ``beams``
    wide, if given), NaN or inf, a negative range or distance, a bearing outside
    [-pi, pi]. The one check of every policy that feeds networks (the composer, e2e):
    argmax over a NaN Q would pick action 0 without a word."""
    scans, goals = _batch("scan", scan), _batch(goal_field, goal)
    if goals.shape[1] != 2 or goals.shape[0] != scans.shape[0]:
        raise DaacInputError(
            f"scan has shape {scans.shape} but {goal_field} {goals.shape}",
            field=goal_field,
            expected=f"shape ({scans.shape[0]}, 2): one (d_g, phi_g) per scan row",
        )
    if beams is not None and scans.shape[1] != beams:
        raise DaacInputError(
            f"got shape {scans.shape}",
            field="scan",
            expected=f"shape (N, {beams}): the beams the network was trained on",
        )
    if not (np.isfinite(scans).all() and np.isfinite(goals).all()):
        raise DaacInputError(
            "scan and goal observations must be finite (got NaN or inf)", field="scan"
        )
    reject_negative(scans, goals, goal_field=goal_field)
    return scans, goals
