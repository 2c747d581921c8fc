"""Pydantic errors of a config dataclass as one :class:`~daac.errors.DaacInputError`.

:class:`~daac.agents.config.DQNConfig` is a strict pydantic dataclass; this module
turns its first validation failure into a DaacInputError that names the field and
what it expects (``a whole number or null``, ``in (0, 1]``, a did-you-mean for a
misspelt key or choice). Apart from the config so that file holds the fields only.
"""

from __future__ import annotations

import functools
import types
import typing
from typing import Annotated, Any

import annotated_types as at
from pydantic import AfterValidator, ValidationError, ValidationInfo
from pydantic.fields import FieldInfo
from pydantic_core import ErrorDetails, PydanticCustomError

from daac._schema_errors import field_path
from daac.argtypes import SEED_EXPECTED, seed_problem
from daac.errors import DaacInputError, did_you_mean

__all__ = ["Seed", "config_error", "daac_errors", "invalid"]


def invalid(name: str, value: Any, expected: str) -> PydanticCustomError:
    """A cross-field failure that keeps our wording (and the field's name) through pydantic."""
    ctx = {"problem": f"invalid value {value!r}", "field": name, "expected": expected}
    return PydanticCustomError("daac", "{problem}", ctx)


def _seed(value: int, info: ValidationInfo) -> int:
    """A seed field's range: the CLI's ``--seed`` one, in its words."""
    problem = seed_problem(value)
    if problem is not None:
        ctx = {"problem": problem, "field": info.field_name or "seed", "expected": SEED_EXPECTED}
        raise PydanticCustomError("daac", "{problem}", ctx)
    return value


Seed = Annotated[int, AfterValidator(_seed)]
"""A config's seed: a whole number in 0..2**63-1, refused at load as ``--seed`` is."""


def _unwrap(tp: Any) -> tuple[Any, list[Any], bool]:
    """(base type, range constraints, may be None) of a field annotation."""
    meta: list[Any] = []
    optional = False
    while True:
        origin = typing.get_origin(tp)
        if origin is Annotated:
            for m in tp.__metadata__:
                meta += m.metadata if isinstance(m, FieldInfo) else [m]
            tp = typing.get_args(tp)[0]
        elif origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            optional = optional or len(args) < len(typing.get_args(tp))
            tp = args[0]
        else:
            return tp, meta, optional


_TYPE_TEXT = {int: "a whole number", float: "a number", bool: "true or false", str: "text"}


def _expected_type(tp: Any) -> str:
    """A field's type as a user reads it: ``a whole number or null``."""
    base, _, optional = _unwrap(tp)
    text = _TYPE_TEXT.get(base) or ("a mapping" if typing.get_origin(base) is dict else str(base))
    if _fields(base):  # a nested model (the PQN config's bar)
        text = "a mapping with keys " + ", ".join(_fields(base))
    return text + (" or null" if optional else "")


def _bounds(tp: Any, metadata: list[Any]) -> str:
    """A field's range constraints as a user reads them: ``>= 1``, ``in [0, 1]``, ``in (0, 1]``."""
    _, inner, optional = _unwrap(tp)
    metadata = metadata + inner
    lo = next((m for m in metadata if isinstance(m, at.Ge | at.Gt)), None)
    hi = next((m for m in metadata if isinstance(m, at.Le)), None)
    text = "a finite number"
    if lo is not None:
        closed = isinstance(lo, at.Ge)
        lo_v = lo.ge if isinstance(lo, at.Ge) else lo.gt
        if hi is not None:
            text = f"in {'[' if closed else '('}{lo_v:g}, {hi.le:g}]"
        else:
            text = f"{'>=' if closed else '>'} {lo_v:g}"
    return text + (" or null" if optional else "")


def _fields(owner: Any) -> dict[str, FieldInfo]:
    """The fields of a pydantic dataclass or model (none for anything else)."""
    fields = getattr(owner, "__pydantic_fields__", None)
    return fields if isinstance(fields, dict) else {}


def _deepest(cls: type, loc: tuple[int | str, ...]) -> tuple[int, Any, FieldInfo | None]:
    """How many keys of ``loc`` name fields under ``cls`` (nested models walked into:
    ``bar.min_success``), the class holding the last of them and its FieldInfo."""
    owner: Any = cls
    info: FieldInfo | None = None
    for depth, part in enumerate(loc):
        found = _fields(owner).get(part) if isinstance(part, str) else None
        if found is None:
            return depth, owner, info
        info = found
        if depth < len(loc) - 1:
            owner = _unwrap(found.annotation)[0]
    return len(loc), owner, info


def config_error(err: ErrorDetails, cls: type) -> DaacInputError:
    """One pydantic error on a field of the config class ``cls`` (a pydantic dataclass or
    model) as a DaacInputError in the package's words, never pydantic's."""
    kind, value, ctx = err["type"], err.get("input"), dict(err.get("ctx") or {})
    if kind == "daac":
        return DaacInputError(ctx["problem"], field=ctx["field"], expected=ctx["expected"])
    loc = tuple(err["loc"])
    name = field_path(loc)
    if kind == "value_error":  # a check across fields (a model validator's ValueError)
        return DaacInputError(str(ctx.get("error", err["msg"])), field=name or None)
    depth, owner, info = _deepest(cls, loc)
    if kind in ("unexpected_keyword_argument", "extra_forbidden"):
        names = list(_fields(owner))
        key = str(loc[-1]) if loc else ""
        return DaacInputError(
            f"unknown key {key!r}",
            field=name,
            expected="one of " + ", ".join(names),
            hint=did_you_mean(key, names),
        )
    name = field_path(loc[: max(depth, 1)])  # the field, not a key inside its mapping
    annotation, metadata = (info.annotation, list(info.metadata)) if info else (Any, [])
    if kind == "literal_error":
        options = [str(a) for a in typing.get_args(_unwrap(annotation)[0])]
        return DaacInputError(
            f"invalid value {value!r}",
            field=name,
            expected=" | ".join(options),
            hint=did_you_mean(str(value), options),
        )
    if kind in ("greater_than", "greater_than_equal", "less_than_equal", "finite_number"):
        return DaacInputError(
            f"invalid value {value!r}", field=name, expected=_bounds(annotation, metadata)
        )
    return DaacInputError(
        f"wrong type {type(value).__name__}", field=name, expected=_expected_type(annotation)
    )


_T = typing.TypeVar("_T", bound=type)


def daac_errors(cls: _T) -> _T:
    """Make the constructor (and so ``dataclasses.replace``) raise DaacInputError.

    Pydantic would wrap a ``ValueError`` (which DaacInputError is) raised inside
    validation into its own ValidationError, so the translation sits around ``__init__``.
    """
    init = cls.__init__  # type: ignore[misc]  # the class's own (pydantic's) __init__

    @functools.wraps(init)
    def __init__(self: Any, *args: Any, **kwargs: Any) -> None:
        try:
            init(self, *args, **kwargs)
        except ValidationError as exc:
            errors = exc.errors(include_url=False)
            raise config_error(errors[0], cls) from None

    cls.__init__ = __init__  # type: ignore[misc]
    return cls
