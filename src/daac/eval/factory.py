"""Build any evaluated controller by name: daac, qd, goal, avoid, fixed, e2e, dwa.

The names, the composition setups and the bench rows live in the torch-free
:mod:`daac.eval.setups` (re-exported here).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping
from pathlib import Path

from daac.agents.pretrained import SHIPPED, SHIPPED_ROBOT, load_weights
from daac.baselines.dwa import DWAPolicy
from daac.baselines.e2e import E2EPolicy
from daac.compose import DAAC, AvoidOnly, Composer, FixedLambda, GoalOnly, QDecomposition
from daac.compose.composer import TorchQModel
from daac.compose.rules import Rule, weighs_avoid, weighs_goal
from daac.errors import DaacInputError, nearest, unknown_choice
from daac.eval.planned import with_planner
from daac.eval.policy import ComposedPolicy, Policy
from daac.eval.setups import (
    BENCH_ROWS,
    COMPOSED,
    DEFAULT_SETUP,
    POLICY_NAMES,
    SETUPS,
    Setup,
    setup_named,
)
from daac.planning import PlannerConfig
from daac.safety import ShieldConfig
from daac.safety.policy import ShieldedPolicy
from daac.sim.action_sets import ACTION_SETS, action_table
from daac.sim.config import LidarConfig, RobotConfig

__all__ = [
    "BENCH_ROWS",
    "COMPOSED",
    "DEFAULT_SETUP",
    "POLICY_NAMES",
    "SETUPS",
    "Setup",
    "composition_rule",
    "make_policy",
    "policy_for_row",
    "setup_named",
]


def composition_rule(name: str, setup: Setup, *, lam: float = 1.0) -> Rule:
    """The rule behind a composed policy name."""
    fixed = FixedLambda(lam)  # checks lam before it is formatted into the name
    rules: dict[str, Rule] = {
        "daac": DAAC(k_d=setup.k_d, c_t=setup.c_t, d_close=setup.d_close),
        "qd": QDecomposition(),
        "goal": GoalOnly(),
        "avoid": AvoidOnly(),
        "fixed": dataclasses.replace(fixed, name=f"fixed{lam:g}"),
    }
    return rules[name]


def check_actions(meta: dict, robot: RobotConfig, name: str) -> None:
    """The network's action table (model.json ``actions``) is the robot's."""
    actions = meta.get("actions")
    if actions is None:
        return
    mine = [list(map(float, a)) for a in robot.actions]
    theirs = [list(map(float, a)) if isinstance(a, list) else a for a in actions]
    if theirs != mine:
        raise DaacInputError(
            f"the {name} network was trained on the actions {actions}, not the robot's {mine}",
            field="actions",
            expected="a network trained on the robot's action table (Table 1 by default)",
        )


def check_lidar(meta: dict, lidar: LidarConfig, name: str, d_l: float | None) -> None:
    """Refuse a scan the Avoidance network can't take; warn when it differs from training."""
    scan = (meta.get("input") or {}).get("scan") or {}
    beams = (meta.get("network") or {}).get("beams", scan.get("beams"))
    if beams is not None and int(beams) != lidar.beams:
        raise DaacInputError(
            f"the scenario's lidar has {lidar.beams} beams but the {name} network takes {beams}",
            field="lidar.beams",
            expected=f"a lidar of {beams} beams, or an Avoidance network trained on {lidar.beams}",
        )
    fov = scan.get("fov")
    seen = lidar.range_max if d_l is None else min(d_l, lidar.range_max)
    trained = scan.get("range_clip") or scan.get("range_max")
    notes = []
    if fov is not None and abs(float(fov) - lidar.fov) > 1e-6:
        deg, was = math.degrees(lidar.fov), math.degrees(float(fov))
        notes.append(f"a {deg:g} deg field of view (trained: {was:g})")
    if trained is not None and seen > float(trained) + 1e-9:
        cap = float(trained)
        notes.append(
            f"ranges up to {seen:g} m but was trained on scans of at most {cap:g} m"
            f" (clip them with d_l = {cap:g}, --d-l {cap:g})"
        )
    if notes:
        warnings.warn(
            f"the {name} network will see {'; and '.join(notes)}; its decisions may be poor",
            stacklevel=3,
        )


def check_robot(
    meta: dict, robot: RobotConfig, name: str, assumed: Mapping[str, float] | None = None
) -> None:
    """Warn when the robot is not the one the network learned on (model.json
    ``input.robot``, else ``assumed``: checkpoints before session 22 do not record it): a
    larger disc than it learned to keep a berth for, or another decision period (each
    action held longer or shorter than the steps its values count)."""
    trained = (meta.get("input") or {}).get("robot") or assumed or {}
    notes = []
    radius, dt = trained.get("radius"), trained.get("dt")
    if radius is not None and robot.radius > float(radius) + 1e-9:
        notes.append(f"a {robot.radius:g} m robot (trained: {float(radius):g} m)")
    if dt is not None and abs(robot.dt - float(dt)) > 1e-9:
        notes.append(f"decisions every {robot.dt:g} s (trained: {float(dt):g} s)")
    if notes:
        warnings.warn(
            f"the {name} network will drive {'; and '.join(notes)}; its decisions may be poor",
            stacklevel=3,
        )


def _assumed(ref: str | Path, weights_dir: str | Path | None) -> Mapping[str, float] | None:
    """The robot a shipped network learned on (``SHIPPED_ROBOT``); None for the user's."""
    shipped = weights_dir is None and isinstance(ref, str) and ref in SHIPPED
    return SHIPPED_ROBOT if shipped else None


def make_policy(
    name: str,
    *,
    weights_dir: str | Path | None = None,
    robot: RobotConfig | None = None,
    lidar: LidarConfig | None = None,
    setup: str | Setup = DEFAULT_SETUP,
    lam: float = 1.0,
    planner: str | None = None,
    planner_config: PlannerConfig | None = None,
    shield: bool | ShieldConfig = False,
    shield_actions: str | None = None,
    goal_weights: str | Path | None = None,
    avoid_weights: str | Path | None = None,
) -> Policy:
    """A Policy by name; composed ones load the goal and avoid weights (shipped by default).

    Args:
        name: one of POLICY_NAMES.
        weights_dir: a folder holding goal/, avoid/ (and e2e/) checkpoints;
            None uses the weights shipped in the package.
        robot / lidar: the robot DWA plans for (default: the paper's Turtlebot2);
            ``lidar`` is also checked against the Avoidance network (beam count).
        setup: the Avoidance network and DAAC constants of composed policies, by
            name (SETUPS) or as a Setup (``dataclasses.replace`` one to vary it).
        lam: the constant lambda of ``fixed``.
        planner / planner_config: the global planner in front (``"astar"``) and its
            PlannerConfig (None: the default; e.g. ``mark_scan=True``).
        shield: put the policy behind the safety shield (:mod:`daac.safety`;
            True = the default ShieldConfig) for ``robot`` and ``lidar``.
        shield_actions: an action set extending the policy's (e.g. ``spin-stop``
            behind a Table 1 policy) whose extra actions only the shield may run
            (recovery: stop, rotate in place; docs/shield.md); the robot drives
            with it. None: the policy's own actions.
        goal_weights / avoid_weights: the Goal / Avoidance network: a shipped
            name, a model folder or a ``daac train`` run folder (default: the
            setup's). A composed policy loads only the skills its rule weighs
            (``goal``: no Avoidance network, ``avoid``: no Goal network).
    """
    from daac.agents.pretrained import load_weights_ref

    check_policy_args(
        name, robot=robot, lidar=lidar, setup=setup, planner_config=planner_config,
        weights_dir=weights_dir, shield=shield,
    )  # fmt: skip
    st = setup_named(setup) if isinstance(setup, str) else setup
    if robot is None and name in COMPOSED:  # the robot the setup's skills were trained for
        robot = RobotConfig(actions=action_table(st.action_set))
    robot = robot or RobotConfig()
    if shield is not False:
        inner = make_policy(
            name, weights_dir=weights_dir, robot=robot, lidar=lidar, setup=setup, lam=lam,
            planner=planner, planner_config=planner_config, goal_weights=goal_weights,
            avoid_weights=avoid_weights,
        )  # fmt: skip
        config = shield if isinstance(shield, ShieldConfig) else None
        flag = "--shield-actions"
        shield_bot = shield_robot(robot, shield_actions, flag)
        shielded = ShieldedPolicy(inner, shield_bot, lidar or LidarConfig(), config, flag)
        if shielded.recovery is not None:  # as its bench row is named: daac+shield-spin-stop
            shielded.name += f"-{shield_actions}"
        return shielded
    if shield_actions is not None:
        raise DaacInputError(
            "shield actions without the shield", field="--shield-actions", expected="--shield"
        )
    if planner is not None:  # the setup as it runs behind the planner (its planner_c_t)
        inner = make_policy(
            name, weights_dir=weights_dir, robot=robot, lidar=lidar, setup=st.behind_planner(),
            lam=lam, goal_weights=goal_weights, avoid_weights=avoid_weights,
        )  # fmt: skip
        _keep_setup_name(inner, setup)
        return with_planner(inner, planner, planner_config, lidar)
    if name == "dwa":
        return DWAPolicy(robot, lidar or LidarConfig())
    table = robot.action_array  # checkpoints must match it
    if name == "e2e":
        model, meta = load_weights("e2e", weights_dir, expect_actions=table)
        check_robot(meta, robot, "e2e", _assumed("e2e", weights_dir))
        e2e = E2EPolicy(model)
        e2e.weights = {"e2e": _weights_id("e2e", meta)}
        e2e.actions = robot.actions
        return e2e
    weights: dict[str, str] = {}
    rule = composition_rule(name, st, lam=lam)
    # Only the skills the rule weighs load: `--policy goal` needs no Avoidance network
    # (nor `--policy avoid` a Goal network), so a bad path to the other does not matter.
    goal: TorchQModel | None = None
    avoid: TorchQModel | None = None
    if weighs_goal(rule):
        ref = goal_weights or st.goal_weights
        net, meta = load_weights_ref(
            ref, kind="goal", weights_dir=weights_dir, field="--goal-weights", expect_actions=table
        )
        check_robot(meta, robot, str(ref), _assumed(ref, weights_dir))
        weights["goal"] = _weights_id(ref, meta)
        goal = TorchQModel(net)
    if weighs_avoid(rule):
        ref = avoid_weights or st.avoid_weights
        net, meta = load_weights_ref(
            ref,
            kind="avoid",
            weights_dir=weights_dir,
            field="--avoid-weights",
            expect_actions=table,
        )
        check_lidar(meta, lidar or LidarConfig(), str(ref), st.d_l)
        check_robot(meta, robot, str(ref), _assumed(ref, weights_dir))
        weights["avoid"] = _weights_id(ref, meta)
        avoid = TorchQModel(net)
    # may_stop / hold_turn are choices of the composition: a skill alone runs as trained
    fused = name not in ("goal", "avoid")
    exclude = stop_actions(robot, st) if fused else ()
    composer = Composer(goal, avoid, rule, d_l=st.d_l, exclude=exclude)
    policy = ComposedPolicy(
        composer, name=rule.name, actions=robot.actions, hold_turn=st.hold_turn and fused
    )
    policy.weights = weights
    policy.setup = setup if isinstance(setup, str) else None
    return policy


def check_policy_args(name: object, **args: object) -> None:
    """One DaacInputError for a :func:`make_policy` argument of the wrong kind: a name that
    is no policy's (None or 3 were a TypeError from the did-you-mean), a robot, lidar,
    setup, planner config or weights folder of another type (an AttributeError or
    TypeError deep in DWA, the beam check or the loader; a planner config of text ran
    until the first step), a shield that is neither a bool nor a ShieldConfig (0 or
    "no" put the policy behind one)."""
    if not isinstance(name, str) or name not in POLICY_NAMES:
        raise unknown_choice("policy", str(name), POLICY_NAMES, field="--policy")
    kinds: dict[str, tuple[tuple[type, ...], str]] = {
        "robot": ((RobotConfig, type(None)), "a daac.sim.config.RobotConfig, or None"),
        "lidar": ((LidarConfig, type(None)), "a daac.sim.config.LidarConfig, or None"),
        "setup": ((str, Setup), f"a setup name ({' | '.join(SETUPS)}) or a Setup"),
        "planner_config": ((PlannerConfig, type(None)), "a PlannerConfig, or None"),
        "weights_dir": ((str, Path, type(None)), "a folder (str or Path), or None"),
        "shield": ((bool, ShieldConfig), "True, False or a ShieldConfig"),
    }
    for field, value in args.items():
        types, expected = kinds[field]
        if not isinstance(value, types):
            raise DaacInputError(
                f"got {type(value).__name__} {value!r}", field=field, expected=expected
            )


def _keep_setup_name(policy: Policy, setup: str | Setup) -> None:
    """Record the setup's name on a composed policy built from its planner form."""
    if isinstance(setup, str) and hasattr(policy, "setup"):
        policy.setup = setup


def stop_actions(robot: RobotConfig, setup: Setup) -> tuple[int, ...]:
    """The robot's stop actions (v = w = 0) if the setup leaves them out of eq. (17)."""
    if setup.may_stop:
        return ()
    return tuple(i for i, (v, w) in enumerate(robot.actions) if v == 0.0 and w == 0.0)


SHIELD_SUFFIX = "+shield"


def shield_robot(robot: RobotConfig, shield_actions: str | None, field: str) -> RobotConfig:
    """The robot the shield drives: ``robot`` itself, or with the action set whose extra
    actions the shield may run (recovery; ``ShieldedPolicy`` checks it extends the
    policy's); an unknown set is one error naming ``field``."""
    if shield_actions is None:
        return robot
    return dataclasses.replace(robot, actions=action_table(shield_actions, field=field))


def _weights_id(ref: str | Path, meta: dict) -> str:
    """``REF sha256:HEX``: which network a result used (provenance)."""
    sha = (meta.get("weights") or {}).get("sha256", "?")
    return f"{ref} sha256:{sha}"


def policy_for_row(
    row: str,
    weights_dir: str | Path | None = None,
    *,
    goal_weights: str | Path | None = None,
    avoid_weights: str | Path | None = None,
    behind_planner: bool = False,
) -> Policy:
    """The policy of a bench row: ``NAME`` (default setup) or ``NAME-SETUP`` for a composed
    one, either followed by ``+planner`` for the A* planner in front of it; a final
    ``+shield`` puts it behind the safety shield, ``+shield-ACTIONSET`` behind the shield
    with that set's extra actions as recovery (e.g. ``daac+shield-spin-stop``).
    ``behind_planner``: build the row's setup as it runs behind the planner
    (:meth:`Setup.behind_planner`; ``ROW+planner`` sets it for ``ROW``)."""
    head, shield, acts = row.rpartition(SHIELD_SUFFIX)
    if shield and head and (not acts or acts.startswith("-")):
        inner = policy_for_row(
            head, weights_dir, goal_weights=goal_weights, avoid_weights=avoid_weights
        )
        if not acts:  # ROW+shield: the inner policy's own action table
            shielded = ShieldedPolicy(inner)
        else:  # ROW+shield-ACTIONSET: the shield may also run that set's extra actions
            flag = f"--policies {row}"
            robot = shield_robot(RobotConfig(), acts[1:], flag)
            shielded = ShieldedPolicy(inner, robot, field=flag)
        shielded.name = row
        return shielded
    base, plus, extra = row.partition("+")
    if plus and extra == "planner":
        inner = policy_for_row(
            base, weights_dir, goal_weights=goal_weights, avoid_weights=avoid_weights,
            behind_planner=True,
        )  # fmt: skip
        return with_planner(inner, "astar")
    if plus:  # a misspelt suffix: the row as it would read with the nearest one
        suffix = nearest(extra, ("planner", SHIELD_SUFFIX[1:]))
        raise DaacInputError(
            f"unknown policy '{row}'",
            field="--policies",
            expected="ROW, ROW+planner or ROW+shield",
            hint=f"did you mean '{base}+{suffix}'?" if suffix else None,
        )
    name, _, setup = row.partition("-")
    if name not in POLICY_NAMES:  # the field the user wrote, not make_policy's --policy
        raise unknown_choice("policy", name, POLICY_NAMES, field="--policies")
    if setup and not (name in COMPOSED or (name == "dwa" and setup in ACTION_SETS)):
        raise DaacInputError(
            f"unknown policy '{row}'",
            field="--policies",
            expected="a policy name, NAME-SETUP for a composed policy (e.g. daac-paper)"
            " or dwa-ACTIONSET (e.g. dwa-spin-stop)",
        )
    if name == "dwa" and setup:  # dwa-ACTIONSET: DWA over another action set (no networks)
        robot = RobotConfig(actions=action_table(setup, field=f"--policies {row}"))
        policy = make_policy(name, robot=robot)
        policy.name = row
        return policy
    if setup and setup not in SETUPS:
        raise unknown_choice("setup", setup, SETUPS, field=f"--policies {row}")
    named = setup or DEFAULT_SETUP
    policy = make_policy(
        name,
        weights_dir=weights_dir,
        setup=setup_named(named).behind_planner() if behind_planner else named,
        goal_weights=goal_weights,
        avoid_weights=avoid_weights,
    )
    _keep_setup_name(policy, named)
    if setup:
        policy.name = row
    return policy


def load_user_policy(spec: str) -> Policy:
    """The policy ``MODULE:CALLABLE`` names (``daac eval --policy mypkg.nav:make``).

    ``MODULE`` is an importable module (the current folder is searched first) or
    a ``.py`` file; ``CALLABLE`` is called with no arguments and must return a
    :class:`~daac.eval.policy.Policy` (``name``, ``last``, ``reset(num)``,
    ``act(obs)``), e.g. a ``ComposedPolicy`` over your own skills
    (docs/composition.md). A Policy object itself may be named instead.
    """
    import importlib
    import importlib.util
    import sys

    module_name, _, attr = spec.partition(":")
    expected = "MODULE:CALLABLE returning a Policy (e.g. mypkg.nav:make_policy)"
    if not module_name or not attr:
        raise DaacInputError(
            f"'{spec}' is not MODULE:CALLABLE", field="--policy", expected=expected
        )
    if module_name.endswith(".py"):
        path = Path(module_name)
        if not path.is_file():
            raise DaacInputError("no such Python file", file=path, field="--policy")
        loader_spec = importlib.util.spec_from_file_location(path.stem, path)
        assert loader_spec is not None and loader_spec.loader is not None
        module = importlib.util.module_from_spec(loader_spec)
        loader_spec.loader.exec_module(module)
    else:
        if "" not in sys.path and "." not in sys.path:
            sys.path.insert(0, "")
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as e:
            if e.name is None or not module_name.startswith(e.name):
                raise  # the user's module failed importing something else: show it
            raise DaacInputError(
                f"no module named '{module_name}'", field="--policy", expected=expected
            ) from None
    target = module
    for part in attr.split("."):
        if not hasattr(target, part):
            raise DaacInputError(
                f"module '{module_name}' has no '{attr}'", field="--policy", expected=expected
            )
        target = getattr(target, part)
    policy = target if isinstance(target, Policy) else target() if callable(target) else target
    if not isinstance(policy, Policy):
        raise DaacInputError(
            f"'{spec}' gave a {type(policy).__name__}, not a Policy",
            field="--policy",
            expected="an object with name, last, reset(num) and act(obs) (daac.eval.policy.Policy)",
        )
    return policy
