"""The one YAML reader (and scenario writer) of the package: strict, safe, with clear errors.

Scenario files, ROS map YAMLs, ``daac train --config`` files and ``--set``
values are all read by :class:`StrictLoader`, a ``yaml.SafeLoader`` that

* rejects duplicate keys and non-text keys (YAML would silently keep the last
  duplicate, or turn ``1: x`` into an int key);
* reads ``1e-3`` / ``5e-2`` as the numbers they are (YAML 1.1 wants a dot,
  ``1.0e-3``; without this resolver ``5e-2`` is the text '5e-2').

Every problem is one :class:`~daac.errors.DaacInputError` naming the file.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from daac.errors import DaacInputError

__all__ = [
    "FlowDict",
    "FlowList",
    "ScenarioDumper",
    "StrictLoader",
    "describe_value",
    "parse_yaml",
    "read_yaml_mapping",
]


# libyaml's parser when PyYAML has it (~10x faster on big files: 10^5 obstacles), else PyYAML's
_BaseLoader: type[yaml.SafeLoader] = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class StrictLoader(_BaseLoader):  # type: ignore[misc, valid-type]
    """SafeLoader that rejects duplicate and non-text keys and reads ``1e-3`` as a number."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[str] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            if not isinstance(key, str):
                raise yaml.constructor.ConstructorError(
                    "while reading a mapping",
                    node.start_mark,
                    f"the key {key!r} is not text (put it in quotes)",
                    key_node.start_mark,
                )
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    "while reading a mapping",
                    node.start_mark,
                    f"duplicate key {key!r}",
                    key_node.start_mark,
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


# YAML 1.1 wants a dot in a float (1.0e-3); people write 1e-3. Read it as the number it is.
StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def describe_value(value: Any) -> str:
    """A short description of a YAML value for an error message."""
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"{str(value).lower()} (a yes/no value)"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return f"the text {value!r}" if len(value) <= 40 else f"the text {value[:37]!r}..."
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)} item{'s' if len(value) != 1 else ''}"
    return f"a {type(value).__name__}"


def parse_yaml(text: str, *, file: str | Path | None = None, field: str | None = None) -> Any:
    """``text`` parsed by :class:`StrictLoader`; a syntax error is a DaacInputError."""
    try:
        return yaml.load(text, Loader=StrictLoader)  # StrictLoader is a SafeLoader
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise DaacInputError(
            f"invalid YAML{where}: {e.problem or e.context}", file=file, field=field
        ) from None
    except yaml.YAMLError as e:
        raise DaacInputError(f"invalid YAML: {e}", file=file, field=field) from None
    except RecursionError:
        raise DaacInputError("invalid YAML: nested too deeply", file=file, field=field) from None


IMAGE_SUFFIXES = (".pgm", ".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def read_yaml_mapping(path: str | Path, *, what: str, expected: str) -> dict[str, Any]:
    """The top-level mapping of YAML file ``path``, or a DaacInputError saying why not.

    Args:
        what: what the file is, for messages ("scenario file", "map YAML file").
        expected: what the mapping should hold, for messages.
    """
    p = Path(path)
    file = str(path)
    if not p.exists():
        raise DaacInputError(f"{what} not found", file=file, expected=f"a {what}")
    if not p.is_file():
        raise DaacInputError("is not a file", file=file, expected=f"a {what}")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        image = p.suffix.lower() in IMAGE_SUFFIXES
        raise DaacInputError(
            f"cannot read the file: not UTF-8 text ({e.reason})"
            + ("; it looks like an image" if image else ""),
            file=file,
            expected=f"a YAML {what}"
            + (" (a map image goes in a map YAML's image: key)" if image else ""),
        ) from None
    except OSError as e:
        raise DaacInputError(f"cannot read the file: {e.strerror or e}", file=file) from None
    data = parse_yaml(text, file=file)
    if data is None:
        raise DaacInputError("the file is empty", file=file, expected=expected)
    if not isinstance(data, dict):
        raise DaacInputError(
            f"the file holds {describe_value(data)}, not a mapping", file=file, expected=expected
        )
    return data


# -- writing (scenario files) ------------------------------------------------------------------


class FlowList(list):  # type: ignore[type-arg]
    """A list written in flow style: ``[1.0, 2.0]``."""


class FlowDict(dict):  # type: ignore[type-arg]
    """A mapping written in flow style: ``{center: [0, 0], radius: 1}``."""


class ScenarioDumper(yaml.SafeDumper):
    """SafeDumper with flow-style points and obstacle parameters, lists indented."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        super().increase_indent(flow, False)


ScenarioDumper.add_representer(
    FlowList, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True)
)
ScenarioDumper.add_representer(
    FlowDict, lambda d, v: d.represent_mapping("tag:yaml.org,2002:map", v, flow_style=True)
)
