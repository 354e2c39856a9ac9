"""Exceptions shared across pneutune.

`ConfigError` and friends subclass `ValueError` so callers that only know the standard
library still catch them; the CLI turns any of them into one line and a non-zero exit.
`did_you_mean` is the hint every unknown name or key carries.
"""

from __future__ import annotations

from collections.abc import Iterable


class PneutuneError(Exception):
    """Base of pneutune's own errors."""


class ConfigError(PneutuneError, ValueError):
    """A malformed configuration: the message names the field and the value."""


def closest(word: object, choices: Iterable[str]) -> str | None:
    """The choice closest to `word` (difflib, case-insensitive, "_" = "-"), or None when none is close."""
    import difflib

    # compare as the names are matched; return the choice as spelt
    folded = {str(c).lower().replace("_", "-"): str(c) for c in choices}
    close = difflib.get_close_matches(str(word).strip().lower().replace("_", "-"), list(folded), n=1, cutoff=0.6)
    return folded[close[0]] if close else None


def did_you_mean(word: object, choices: Iterable[str]) -> str:
    """``" (did you mean 'x'?)"`` for the choice `closest` to `word`, or "" when none is close.

    Appended to the one-line error of an unknown name or key, so a typo is answered with its fix
    (``--controller selftuning``: did you mean 'self-tuning'?).
    """
    match = closest(word, choices)
    return f" (did you mean {match!r}?)" if match is not None else ""
