"""`--controller-args` of `pneutune simulate` and `pneutune run`: a controller's keyword arguments from the CLI.

- `parse_controller_args`: inline JSON, or ``@FILE`` (a .json or .toml file whose top level is the table);
- `check_plain`: plain values only (numbers, strings, booleans, arrays, tables), the one check a sweep spec's
  ``[[controllers]] args`` gets too (`pneutune.sweep.spec`);
- `merge_args`: the user's arguments over what the command sets itself (`pneutune run --session`), a table such as
  ``fine_settings`` merged key by key;
- `blamed_on_args`: the builder's refusal of an argument as one line naming the key and the value.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from pneutune.errors import ConfigError, did_you_mean

__all__ = ["OPTION", "blamed_on_args", "check_plain", "merge_args", "parse_controller_args", "show"]

#: The option's name, as every message names it.
OPTION = "--controller-args"

#: An error of `check_plain`: (table, key, value, why) -> the exception to raise.
ErrorFactory = Callable[[str, str, Any, str], Exception]


def show(v: Any) -> str:
    """A value as a message shows it: TOML's true/false, else its repr, cut at 60 characters."""
    if isinstance(v, bool):
        return "true" if v else "false"
    s = v.isoformat() if hasattr(v, "isoformat") else repr(v)  # TOML dates and times as written
    return s if len(s) <= 60 else s[:57] + "..."


def key_text(k: Any) -> str:
    """A key as a message shows it: bare when plain, quoted when it holds spaces or control characters."""
    k = str(k)
    return k if k and k.isprintable() and not any(c.isspace() for c in k) else repr(k)


def check_plain(table: str, obj: dict, error: ErrorFactory) -> None:
    """Controller arguments must be plain data (numbers, strings, booleans, arrays, tables): `error` builds the
    exception for the first that is not (a nested table's name is ``table.key``, or ``key`` when `table` is "")."""
    for k, v in obj.items():
        if isinstance(v, dict):
            check_plain(f"{table}.{key_text(k)}" if table else key_text(k), v, error)
        elif isinstance(v, list):
            for x in v:
                check_plain(table, {k: x}, error)
        elif isinstance(v, float) and not math.isfinite(v):
            raise error(table, k, v, "expected a finite number")
        elif not isinstance(v, (bool, int, float, str)):
            raise error(table, k, v, "expected a number, string, boolean, array or table")


def _cli_error(table: str, k: Any, v: Any, why: str) -> ConfigError:
    where = f"{table}.{key_text(k)}" if table else key_text(k)
    return ConfigError(f"{OPTION}: {where} = {show(v)}: {why}")


def parse_controller_args(text: str | None) -> dict[str, Any]:
    """The keyword arguments of ``--controller-args TEXT``: a JSON object inline, or ``@FILE`` (.json or .toml,
    its top level the table); {} for None.  ConfigError (a ValueError, one line) for malformed text, a top level
    that is not a table, or a value that is not plain data; OSError (one line) for a file it cannot read."""
    if text is None:
        return {}
    if text.startswith("@"):
        data = _read_file(Path(text[1:]))
        src = text
    else:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{OPTION}: not valid JSON ({exc.msg}, column {exc.colno}): {show(text)}") from None
        src = "the JSON"
    if not isinstance(data, dict):
        raise ConfigError(f"{OPTION}: {src} is {show(data)}: expected a table of keyword arguments ({{...}})")
    check_plain("", data, _cli_error)
    return data


def _read_file(path: Path) -> Any:
    """The content of an ``@FILE``: JSON or TOML by its suffix."""
    suffix = path.suffix.lower()
    if suffix not in (".json", ".toml"):
        raise ConfigError(f"{OPTION}: @{path}: expected a .json or .toml file")
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise OSError(f"cannot read {OPTION} @{path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{OPTION}: @{path}: not UTF-8 text") from None
    try:
        return tomllib.loads(text) if suffix == ".toml" else json.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{OPTION}: @{path}: not valid TOML ({' '.join(str(exc).split())})") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{OPTION}: @{path}: not valid JSON ({exc.msg}, line {exc.lineno})") from None


def merge_args(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """`over` on `base`, the user's winning; a table both have (``fine_settings``) merged key by key, so one
    setting of the user's does not drop the others the command set."""
    out = dict(base)
    for k, v in over.items():
        out[k] = {**out[k], **v} if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _settings_of(kind: str) -> tuple[str, ...]:
    """The names a self-tuner takes (for the closest-name hint); () for the other controllers."""
    if not kind.startswith("self-tuning"):
        return ()
    import dataclasses

    from pneutune.control.self_tuning_config import SelfTuningConfig

    return tuple(f.name for f in dataclasses.fields(SelfTuningConfig))


@contextmanager
def blamed_on_args(kind: str, args: dict[str, Any]) -> Iterator[None]:
    """Build the controller `kind` inside: with `args`, its builder's refusal (an unknown keyword, a bad value)
    becomes one ConfigError line naming the option, the key and the value.  Without `args` nothing is caught (a
    TypeError then is a bug, reported as one)."""
    if not args:
        yield
        return
    try:
        yield
    except TypeError as exc:
        m = re.search(r"unexpected keyword argument '([^']+)'", str(exc))
        if m is not None and m.group(1) in args:
            k = m.group(1)
            raise ConfigError(
                f"{OPTION}: {key_text(k)} = {show(args[k])}: not an argument of --controller {kind}"
                f"{did_you_mean(k, _settings_of(kind))}"
            ) from None
        raise ConfigError(f"{OPTION}: {_one_line(exc)} (--controller {kind})") from None
    except ValueError as exc:
        msg = _one_line(exc)
        named = [k for k in args if re.search(rf"\b{re.escape(str(k))}\b", msg)]
        if not named:
            raise  # not about an argument of the user's (e.g. the plant): as it is
        k = named[0]
        given = "" if show(args[k]) in msg else f"; given {key_text(k)} = {show(args[k])}"  # the value, named once
        raise ConfigError(f"{OPTION}: {msg} (--controller {kind}{given})") from None


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__
