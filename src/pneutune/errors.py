"""Exceptions shared across pneutune.

`ConfigError` and friends subclass `ValueError` so callers that only know the standard
library still catch them; the CLI turns any of them into one line and a non-zero exit.
"""


class PneutuneError(Exception):
    """Base of pneutune's own errors."""


class ConfigError(PneutuneError, ValueError):
    """A malformed configuration: the message names the field and the value."""
