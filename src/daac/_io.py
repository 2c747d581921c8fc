"""Output files, written safely: the one atomic-write helper of the package (bottom layer).

Every result, trace, picture and checkpoint goes through here, so three rules
hold everywhere:

* **Atomic over regular files only.** A new path or an existing regular file
  is written to a temporary file in the same folder, fsynced, then moved into
  place with ``os.replace``: a reader sees the old file or the new one, never
  half of one.
* **Never replace what isn't a regular file.** A character device or a FIFO
  (``/dev/stdout``, ``/dev/null``, a named pipe) is written *through*: the
  bytes go into it and the node stays. A directory, a symlink, a block device
  or a socket at the path is refused with a :class:`DaacInputError`; so is a
  path whose folder is a file. Errors of the write itself (``/dev/full``: no
  space left) are DaacInputErrors naming the file too.
* **The umask is respected.** ``mkstemp`` creates 0600 files; a new output
  gets ``0666 & ~umask`` (0644 under umask 022), and a replaced regular file
  keeps its mode.

It also holds the one reader of the JSON files daac wrote and is handed back
(:func:`read_json`): a damaged one is a DaacInputError, never json's traceback.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import stat
import tempfile
import threading
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, Any

from daac.errors import DaacInputError

_UMASK_LOCK = threading.Lock()


def current_umask() -> int:
    """The process umask (read by setting and restoring it, under a lock)."""
    with _UMASK_LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def _fsync_dir(directory: Path) -> None:
    """Persist a rename in ``directory`` (POSIX; a no-op where directories can't be opened)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _io_error(path: Path, exc: OSError, doing: str) -> DaacInputError:
    reason = exc.strerror or str(exc)
    return DaacInputError(f"cannot {doing}: {reason}", file=path)


def _target_kind(path: Path) -> str:
    """'new', 'regular' or 'through' (char device / FIFO); refuses everything else."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return "new"
    except NotADirectoryError:
        raise DaacInputError(
            "a parent of this path is a file, not a folder", file=path, expected="a writable path"
        ) from None
    except OSError as exc:
        raise _io_error(path, exc, "inspect the output path") from None
    mode = st.st_mode
    if stat.S_ISREG(mode):
        return "regular"
    if stat.S_ISLNK(mode):
        try:
            real = os.stat(path).st_mode
        except OSError:
            real = 0
        # /dev/stdout and friends are symlinks to a pipe or a terminal: write through them.
        if stat.S_ISCHR(real) or stat.S_ISFIFO(real):
            return "through"
        raise DaacInputError(
            "is a symbolic link; refusing to replace it",
            file=path,
            expected="a new path or a regular file",
        )
    if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
        return "through"
    what = "a directory" if stat.S_ISDIR(mode) else "not a regular file"
    raise DaacInputError(
        f"is {what}; refusing to replace it", file=path, expected="a new path or a regular file"
    )


def check_dir(path: str | Path, what: str = "output folder") -> Path:
    """Fail now (before a long run) if folder ``path`` could not be created or used:
    a file at the path, or a file as one of its parents. Creates nothing."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise DaacInputError(f"is a file, not an {what}", file=p, expected="a folder")
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise DaacInputError(
                    f"cannot create the {what}: a parent is a file",
                    file=p,
                    expected="a folder path",
                )
            break
    return p


def ensure_dir(path: str | Path, what: str = "output folder") -> Path:
    """Create folder ``path`` (and parents); a DaacInputError if a file is in the way."""
    p = check_dir(path, what)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise DaacInputError(
            f"cannot create the {what}: a parent is a file", file=p, expected="a folder path"
        ) from None
    except OSError as exc:
        raise _io_error(p, exc, f"create the {what}") from None
    return p


def check_not_an_input(path: str | Path, inputs: Mapping[str, str | Path], field: str) -> None:
    """Refuse an output ``path`` that is one of the command's input files (``inputs``:
    what each is -> its path), as ``daac eval my.yaml --json my.yaml``, which replaced the
    scenario file with the results without a word."""
    out = Path(path)
    for what, source in inputs.items():
        try:
            same = out.exists() and Path(source).is_file() and os.path.samefile(out, source)
        except OSError:
            continue
        if same:
            raise DaacInputError(
                f"is the {what} ({source}): the output would replace it",
                file=out,
                field=field,
                expected="an output path other than the command's input files",
            )


def check_output_path(path: str | Path) -> Path:
    """Fail now (before a long run) if ``path`` can't be written by :func:`atomic_path`.

    Checks what is at the path and that its folder is (or can become) a folder;
    creates nothing.
    """
    target = Path(path)
    if _target_kind(target) != "through":
        for parent in (target.parent, *target.parent.parents):
            if parent.exists():
                if not parent.is_dir():
                    raise DaacInputError(
                        f"{parent} is a file, not a folder", file=target, expected="a writable path"
                    )
                break
    return target


_UNSAFE = re.compile(r"[^A-Za-z0-9_.,+@-]")


def safe_name(text: str) -> str:
    """``text`` as a file-name part: anything but letters, digits and ``_.,+@-`` becomes
    ``_``, and a leading ``.`` or ``-`` too (so never ``..``, a hidden file or an option)."""
    out = _UNSAFE.sub("_", text)[:100] or "_"
    return "_" + out[1:] if out[0] in ".-" else out


def _new_file_mode(target: Path, kind: str) -> int:
    if kind == "regular":
        with contextlib.suppress(OSError):
            return stat.S_IMODE(os.stat(target).st_mode)
    return 0o666 & ~current_umask()


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """A temporary path next to ``path``; installed onto ``path`` when the block succeeds.

    ``suffix`` (default: the target's) lets writers that infer the format from the
    file name (matplotlib, Pillow) see the right extension. A char device or
    FIFO at ``path`` receives the temporary file's bytes instead (see module doc).
    """
    target = Path(path)
    kind = _target_kind(target)
    parent = target.parent if kind != "through" else Path(tempfile.gettempdir())
    if kind != "through":
        ensure_dir(parent)
    try:
        fd, tmp = tempfile.mkstemp(
            dir=parent, prefix=f".{target.name}.", suffix=suffix or target.suffix or ".tmp"
        )
    except OSError as exc:
        raise _io_error(target, exc, "create a file in the output folder") from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        if kind == "through":
            try:
                with open(tmp_path, "rb") as src, open(target, "wb") as dst:
                    shutil.copyfileobj(src, dst)
            except OSError as exc:
                raise _io_error(target, exc, "write") from None
        else:
            try:
                os.chmod(tmp_path, _new_file_mode(target, kind))
                os.replace(tmp_path, target)
            except IsADirectoryError:
                raise DaacInputError(
                    "is a directory; refusing to replace it", file=target, expected="a file path"
                ) from None
            except OSError as exc:
                raise _io_error(target, exc, "write") from None
            _fsync_dir(target.parent)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "w", **kwargs: Any) -> Iterator[IO[Any]]:
    """Open a temporary file next to ``path`` for writing; it replaces ``path`` on success."""
    if not mode.startswith("w"):
        raise ValueError(f"atomic_open writes only, got mode {mode!r}")
    if "b" not in mode:
        kwargs.setdefault("encoding", "utf-8")
    with atomic_path(path) as tmp:
        try:
            with open(tmp, mode, **kwargs) as fh:
                yield fh
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            raise _io_error(Path(path), exc, "write") from None


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (or through a device/FIFO); returns the path."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    """Atomically write ``obj`` as indented JSON (NaN/inf rejected)."""
    text = json.dumps(obj, indent=2, sort_keys=False, allow_nan=False) + "\n"
    return atomic_write_bytes(path, text.encode("utf-8"))


# -- reading what daac wrote earlier ---------------------------------------------------------


def read_input_bytes(path: str | Path, what: str) -> bytes:
    """The bytes of an input file; missing or unreadable (a folder, ...) is one DaacInputError."""
    path = Path(path)
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise DaacInputError(f"missing {what}", file=path) from None
    except OSError as exc:
        raise DaacInputError(f"cannot read {what}: {exc.strerror}", file=path) from None


def _no_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object's pairs as a dict, refusing a key given twice (json keeps the last
    silently, so a hand edit that adds ``"k": 2`` below ``"k": 1`` would win unseen)."""
    obj: dict[str, Any] = {}
    for key, value in pairs:
        if key in obj:
            raise ValueError(f"duplicate key {key!r}")
        obj[key] = value
    return obj


def read_json(path: str | Path, what: str = "JSON file") -> dict[str, Any]:
    """A JSON object from ``path``; any problem is a DaacInputError naming the file.

    Every JSON file daac reads back (model.json, state.json, config.json,
    navigator.json, ensemble.json) comes through here, so a damaged or hand-edited
    one is never json's traceback: not UTF-8, invalid JSON, a key given twice, a
    number of thousands of digits (Python's int limit) or nesting deeper than the
    parser's recursion all read ``FILE: PROBLEM``.
    """
    path = Path(path)
    raw = read_input_bytes(path, what)
    try:
        obj = json.loads(raw.decode("utf-8"), object_pairs_hook=_no_duplicate_keys)
    except UnicodeDecodeError as exc:
        raise DaacInputError(f"not UTF-8 text: {exc.reason}", file=path) from None
    except json.JSONDecodeError as exc:
        raise DaacInputError(
            f"invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}", file=path
        ) from None
    except RecursionError:
        raise DaacInputError(
            "JSON nested too deeply to read", file=path, expected=f"the {what} daac wrote"
        ) from None
    except ValueError as exc:  # a duplicate key; an integer beyond Python's digit limit
        problem = str(exc).split(";")[0]  # not Python's sys.set_int_max_str_digits() advice
        raise DaacInputError(f"invalid JSON: {problem}", file=path) from None
    if not isinstance(obj, dict):
        raise DaacInputError(
            f"top level is a JSON {type(obj).__name__}", file=path, expected="a JSON object"
        )
    return obj
