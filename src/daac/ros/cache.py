"""The ROS nodes' default export, cached: without a ``navigator`` parameter a node exports
the shipped default setup once (needs torch) into a folder named by its digest, and
prunes the stale ones. Used by :mod:`daac.ros.ros1` and :mod:`daac.ros.ros2`."""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import re
import shutil
import stat
import tempfile
import time
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from daac.eval.setups import Setup


def default_navigator() -> Path:
    """Export the shipped default setup once into a cache folder (needs torch).

    The folder's name carries :func:`setup_digest`, so a default whose networks or
    constants changed (new weights shipped under the same setup name, another daac or
    export code) is exported anew instead of the old cache being driven. The cache is
    this user's private folder (:func:`cache_home`): a folder in the shared /tmp under
    the predictable name could be planted by another local user, and the node would
    drive their networks. When that folder is not safe to use, the setup is exported
    afresh into a new private temporary folder (not cached; once per process, removed
    when the process exits). Every start prunes: the stale digest folders
    (:func:`prune_cache`, also on a cache hit) and the uncached exports of killed
    nodes (:func:`prune_uncached`).
    """
    from daac.eval.export import export_navigator
    from daac.eval.setups import DEFAULT_SETUP, setup_named

    setup = setup_named(DEFAULT_SETUP)
    name = f"{CACHE_PREFIX}{DEFAULT_SETUP}-{setup_digest(setup)}"
    home = cache_home()
    prune_uncached()
    if home is None:
        warnings.warn(
            f"daac: {Path(tempfile.gettempdir()) / CACHE_HOME.format(uid=os.getuid())} is not"
            " this user's private folder; exporting the default setup afresh (not cached)",
            stacklevel=2,
        )
        return _uncached_export(name, setup)
    out = home / name
    with contextlib.suppress(OSError):  # used now: the pruning of another node keeps it
        os.utime(out)
    if not (out / "navigator.json").exists():
        export_navigator(out, setup, setup_name=DEFAULT_SETUP)
    prune_cache(out)  # on every start, not only a new export: stale digests do not linger
    # the cache's home before session 10 was the temporary folder itself: this user's
    # folders there go once unused for CACHE_GRACE
    prune_cache(Path(tempfile.gettempdir()) / name, keep=1)
    return out


CACHE_HOME = "daac-{uid}"  # the cache's folder in tempfile.gettempdir(), mode 0700


def cache_home() -> Path | None:
    """This user's cache folder, ``daac-UID`` in the temporary folder, made with mode
    0700 if missing; None unless it is a real folder (no symlink) owned by this user
    that no other user can read or write."""
    home = Path(tempfile.gettempdir()) / CACHE_HOME.format(uid=os.getuid())
    with contextlib.suppress(OSError):  # there already (checked below), or not makeable
        home.mkdir(mode=0o700)
    try:
        st = os.lstat(home)
    except OSError:
        return None
    private = stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid()
    return home if private and st.st_mode & 0o077 == 0 else None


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


# This process's uncached exports (an unsafe cache home), by (temporary folder, name):
# exported once per process and removed when it exits.
UNCACHED_PREFIX = "daac-navigator-uncached-"
_UNCACHED: dict[tuple[str, str], Path] = {}


def _uncached_export(name: str, setup: Setup) -> Path:
    """``setup`` exported into a new private temporary folder (mode 0700), once per
    process: a second start in this process reuses it, and the folder is removed when
    the process exits (``atexit``), so an unsafe cache home leaks nothing per start."""
    from daac.eval.export import export_navigator
    from daac.eval.setups import DEFAULT_SETUP

    key = (tempfile.gettempdir(), name)
    out = _UNCACHED.get(key)
    if out is not None and (out / "navigator.json").is_file():
        return out
    folder = Path(tempfile.mkdtemp(prefix=UNCACHED_PREFIX))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    out = folder / name
    export_navigator(out, setup, setup_name=DEFAULT_SETUP)
    _UNCACHED[key] = out
    return out


def prune_uncached(stale: float = CACHE_STALE, now: float | None = None) -> list[Path]:
    """Remove this user's uncached exports (:data:`UNCACHED_PREFIX` folders in the
    temporary folder) older than ``stale`` seconds: those of nodes killed before their
    exit could remove them. Only real folders (no symlinks) the user owns; return them."""
    now = time.time() if now is None else now
    removed = []
    with contextlib.suppress(OSError):
        for entry in Path(tempfile.gettempdir()).glob(UNCACHED_PREFIX + "*"):
            try:
                st = os.lstat(entry)
            except OSError:
                continue
            mine = stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid()
            if mine and now - st.st_mtime > stale:
                shutil.rmtree(entry, ignore_errors=True)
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
