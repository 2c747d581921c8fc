"""One error type for bad user input: it names the file, the field and what was expected."""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from pathlib import Path


class DaacInputError(ValueError):
    """Bad user input (a scenario, a map, a checkpoint, a CLI argument).

    The message reads ``FILE: FIELD: PROBLEM (expected ...)`` so a user can fix
    the input without reading a traceback. The CLI prints it and exits 2.
    """

    def __init__(
        self,
        problem: str,
        *,
        file: str | Path | None = None,
        field: str | None = None,
        expected: str | None = None,
        hint: str | None = None,
    ) -> None:
        self.file = str(file) if file is not None else None
        self.field = field
        self.problem = problem
        self.expected = expected
        self.hint = hint
        parts = [p for p in (self.file, field) if p]
        msg = ": ".join([*parts, problem])
        if expected:
            msg += f" (expected {expected})"
        if hint:
            msg += f"; {hint}"
        super().__init__(msg)

    def in_file(self, file: str | Path) -> DaacInputError:
        """This error naming ``file`` if it names none yet (a field's check that does not
        know which file it reads)."""
        return DaacInputError(
            self.problem,
            file=self.file or file,
            field=self.field,
            expected=self.expected,
            hint=self.hint,
        )


def nearest(name: str, options: Iterable[str]) -> str | None:
    """The closest valid key to a misspelt ``name``, or None if nothing is close."""
    match = difflib.get_close_matches(name, list(options), n=1, cutoff=0.5)
    return match[0] if match else None


def did_you_mean(name: str, options: Iterable[str]) -> str | None:
    """A 'did you mean' hint for a misspelt key, or None."""
    best = nearest(name, options)
    return f"did you mean '{best}'?" if best else None


def unknown_choice(
    what: str,
    name: str,
    options: Iterable[str],
    *,
    field: str | None = None,
    file: str | Path | None = None,
) -> DaacInputError:
    """The error for a name that is not one of ``options`` (listed, with a did-you-mean)."""
    opts = list(options)
    return DaacInputError(
        f"unknown {what} '{name}'",
        file=file,
        field=field,
        expected=" | ".join(opts),
        hint=did_you_mean(name, opts),
    )


def reject_unknown_keys(
    keys: Iterable[object], known: Iterable[str], *, file: str | Path | None = None
) -> None:
    """Raise for the first of ``keys`` that is not ``known`` (listed, with a did-you-mean)."""
    names = tuple(known)
    for key in keys:
        if key not in names:
            raise DaacInputError(
                f"unknown key {key!r}",
                file=file,
                field=str(key),
                expected="one of " + ", ".join(names),
                hint=did_you_mean(str(key), names),
            )


def reject_misspelt_keys(
    keys: Iterable[object],
    known: Iterable[str],
    *,
    file: str | Path | None = None,
    prefix: str = "",
) -> None:
    """Raise for a key that is not ``known`` but is close to a known key that is absent.

    For formats whose readers ignore keys they do not know (added later with a
    default): such a key passes, but a typo of an optional key would read as its
    default without a word, so it gets :func:`reject_unknown_keys`' error. So does a
    known key spelt another way beside the key itself (``kd`` beside ``k_d``), which
    the reader would otherwise drop while the reader's own ``k_d`` holds.
    ``prefix`` is the field path of the mapping (``rule.``).
    """
    present = [str(k) for k in keys]
    names = tuple(known)
    absent = {k.casefold(): k for k in names if k not in present}  # D_L is d_l's typo too
    spelled = {_spelling(k): k for k in names}  # kd, K-D: k_d's spellings, present or not
    for key in present:
        if key in names:
            continue
        folded = key.casefold()
        match = absent.get(folded) or absent.get(nearest(folded, absent) or "")
        match = match or spelled.get(_spelling(key))  # "kd" beside a "k_d" read as it
        if match:
            raise DaacInputError(
                f"unknown key {key!r}",
                file=file,
                field=prefix + key,
                expected="one of " + ", ".join(names),
                hint=f"did you mean '{match}'?",
            )


def _spelling(key: str) -> str:
    """A key without case, '_' or '-': two keys alike in it are one key spelt two ways
    (no format adds a key that differs from another only so)."""
    return key.casefold().replace("_", "").replace("-", "")
