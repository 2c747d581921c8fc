"""Pydantic validation errors as one :class:`DaacInputError` a user can act on.

Used by every pydantic schema of the package (scenario files, checkpoint
metadata). A schema field can carry :class:`Expect` metadata (how to describe
its expected value); a validator raises :func:`custom_error` to keep its own
wording. The location becomes the field as a user reads it
(``episodes[2].goals[0]``); an unknown key comes with the nearest valid one.
"""

from __future__ import annotations

import types
from dataclasses import dataclass
from typing import Annotated, Any, Union, get_args, get_origin

from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails, PydanticCustomError

from daac._yaml import describe_value
from daac.errors import DaacInputError, did_you_mean

__all__ = ["Expect", "custom_error", "field_path", "translate"]


@dataclass(frozen=True)
class Expect:
    """Annotation metadata: how to describe a field's expected value to a user.

    ``items`` (for a list of fixed meaning per position, such as a pose's x, y and yaw)
    describes its items by index, over what their own type says.
    """

    text: str
    items: tuple[str, ...] = ()


def custom_error(problem: str, expected: str) -> PydanticCustomError:
    """A validation error that keeps our own wording through pydantic."""
    return PydanticCustomError("daac", "{problem}", {"problem": problem, "expected": expected})


def field_path(loc: tuple[int | str, ...]) -> str:
    """A pydantic location as a user reads it: ``episodes[2].goals[0]``."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _unwrap(tp: Any) -> tuple[Any, list[Any]]:
    """Strip Annotated and Optional from a type; return it and the collected metadata."""
    meta: list[Any] = []
    while True:
        origin = get_origin(tp)
        if origin is Annotated:
            meta += list(tp.__metadata__)
            tp = get_args(tp)[0]
        elif origin in (Union, types.UnionType):
            args = [a for a in get_args(tp) if a is not type(None)]
            if len(args) != 1:
                return tp, meta
            tp = args[0]
        else:
            return tp, meta


def _resolve(root: type[BaseModel], loc: tuple[int | str, ...]) -> tuple[Any, list[Any]]:
    """The schema type at ``loc`` under ``root`` and its metadata, or (None, [])."""
    tp: Any = root
    meta: list[Any] = []
    for part in loc:
        tp, more = _unwrap(tp)
        meta += more
        if isinstance(part, str) and isinstance(tp, type) and issubclass(tp, BaseModel):
            fields = {f.alias or name: f for name, f in tp.model_fields.items()}
            if part not in fields:
                return None, []
            tp, meta = fields[part].annotation, list(fields[part].metadata)
        elif isinstance(part, int) and get_origin(tp) is list:
            by_index = next((m.items for m in meta if isinstance(m, Expect) and m.items), ())
            tp = get_args(tp)[0]
            meta = [Expect(by_index[part])] if 0 <= part < len(by_index) else []
        else:
            return None, []
    tp, more = _unwrap(tp)
    return tp, meta + more


def _keys(model: Any) -> list[str]:
    """The keys a block accepts, in declaration order."""
    if isinstance(model, type) and issubclass(model, BaseModel):
        return [f.alias or name for name, f in model.model_fields.items()]
    return []


_ORDER = {
    "greater_than": (">", "gt"),
    "greater_than_equal": (">=", "ge"),
    "less_than": ("<", "lt"),
    "less_than_equal": ("<=", "le"),
}


def _describe(root: type[BaseModel], err: ErrorDetails) -> tuple[str, str | None, str | None]:
    """(problem, expected, hint) for one pydantic error."""
    kind, loc, value = err["type"], tuple(err["loc"]), err.get("input")
    ctx: dict[str, Any] = dict(err.get("ctx") or {})
    tp, meta = _resolve(root, loc)
    expect = next((m.text for m in meta if isinstance(m, Expect)), None)
    show = describe_value(value)
    if kind == "daac":
        return ctx["problem"], ctx["expected"], None
    if kind == "missing":
        return "required key is missing", expect, None
    if kind == "extra_forbidden":
        parent, _ = _resolve(root, loc[:-1])
        keys = _keys(parent)
        key = str(loc[-1])
        return f"unknown key '{key}'", "one of " + ", ".join(keys), did_you_mean(key, keys)
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        keys = _keys(tp)
        return f"got {show}", expect or "a mapping with keys " + ", ".join(keys), None
    if kind in ("list_type", "tuple_type"):
        return f"got {show}", expect or "a list", None
    if kind in ("float_type", "float_parsing"):
        hint = None
        if isinstance(value, str):
            try:
                float(value)
                hint = "write the number without quotes"
            except ValueError:
                pass
        return f"got {show}", expect or "a number", hint
    if kind in ("int_type", "int_parsing", "int_from_float"):
        hint = None
        if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
            hint = f"write {int(value)}, not {value}"
        return f"got {show}", expect or "a whole number", hint
    if kind in ("string_type", "str_type"):
        scalar = isinstance(value, bool | int | float)
        return f"got {show}", expect or "text", "put it in quotes" if scalar else None
    if kind == "string_too_short":
        return "is empty", expect or "non-empty text", None
    if kind == "string_pattern_mismatch":
        return f"got {show}", expect or f"text matching {ctx.get('pattern')}", None
    if kind == "finite_number":
        return f"{value!r} is not a finite number", "a finite number, not NaN or infinity", None
    if kind in ("literal_error", "enum"):
        return f"got {show}", expect or f"one of {ctx.get('expected')}", None
    if kind == "bool_type":
        return f"got {show}", expect or "true or false", None
    if kind in _ORDER:
        op, key = _ORDER[kind]
        bound = ctx.get(key)
        what = "a whole number" if tp is int else "a number"
        shown = f"{bound:g}" if isinstance(bound, int | float) else str(bound)
        return f"{value!r} is not {op} {shown}", expect or f"{what} {op} {shown}", None
    if kind in ("too_short", "too_long"):
        n = ctx.get("actual_length", len(value) if isinstance(value, list) else "?")
        lo, hi = ctx.get("min_length"), ctx.get("max_length")
        fallback = f"{lo} items" if lo == hi else f"at least {lo} items" if lo else f"at most {hi}"
        return f"has {n} item{'s' if n != 1 else ''}", expect or fallback, None
    return err["msg"], expect, None


def translate(
    error: ValidationError, file: str | None, root: type[BaseModel], *, prefix: str = ""
) -> DaacInputError:
    """One DaacInputError for a pydantic ValidationError of ``root``: its most telling problem.

    ``prefix`` is put before every field path (``network`` for a block of a file).
    """
    errors = error.errors(include_url=False)
    # an unknown key usually explains the rest (a misspelt key is also a missing one)
    errors.sort(key=lambda e: e["type"] != "extra_forbidden")
    first = errors[0]
    problem, expected, hint = _describe(root, first)

    def where(e: ErrorDetails) -> str:
        path = field_path(tuple(e["loc"]))
        return ".".join(p for p in (prefix, path) if p)

    if len(errors) > 1:
        others = sorted({where(e) or "(top level)" for e in errors[1:]})
        more = f"{len(errors) - 1} more problem{'s' if len(errors) > 2 else ''}"
        shown = ", ".join(others[:4]) + (", ..." if len(others) > 4 else "")
        hint = "; ".join(filter(None, [hint, f"{more} ({shown})"]))
    return DaacInputError(
        problem, file=file, field=where(first) or None, expected=expected, hint=hint
    )
