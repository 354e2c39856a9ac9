"""The session file `pneutune commission` writes and `pneutune run --session` starts from (docs/commissioning.md).

Schema ``pneutune-session/2`` (JSON, every number in the unit its key names):

- ``format``: "pneutune-session/2"; ``created_iso``, ``created_unix_s``; ``pneutune_version``;
- ``rig``: ``cylinder``, ``backend``, ``sample_time_s``, ``stroke_mm``, ``supply_kpa``,
  ``rig_config_sha256`` (of the merged rig TOML, `config_hash`), ``rig_config_source``, ``device``
  (what the T-series device check read: ``serial_number``, ``product``, firmware; {} on the twin);
- ``model``: ``a1``, ``b2``, ``d``, ``balance_kpa`` (eq. 12), ``structure``, ``residual_std_mm``,
  ``condition_number``, ``rows``, ``theta_covariance`` (3 x 3, of [-a1, b2, d]), ``order`` (ARX orders by
  AIC), ``b2_over_gravity``; when the seal held the load in the travel (stick-slip), the fit on the rows where it
  slid: ``coulomb_kpa`` (the seal's Coulomb term of that fit) and ``sliding_rows``;
- ``balance``: ``balance_kpa`` (= the model's), ``hold_kpa`` (the balance search's), ``liftoff_kpa``;
- ``valve_map``: ``p_eq_kpa``, ``rod_gain``, ``limits_kpa``;
- ``noise``: standard deviations at rest: ``position_mm_std``, ``p1_kpa_std``, ``p2_kpa_std``, ``force_n_std``;
- ``identification``: the travels (amplitude asked and reached; ``held_share``, ``rest_step_mm``,
  ``sliding_rows`` when the seal held the load), Kp, frequency;
- ``friction`` (new in /2, issue 22): ``fit`` (every field of `pneutune.ident.FrictionFit`: Coulomb up and down
  at the reference pressure sum, its pressure slope, breakaway, viscous, Stribeck velocity, what it was fitted
  on; null when nothing could be fitted), ``usable`` (the fit passed `implausible_friction`), ``problem`` (the
  one-line reason when not), ``kp``, ``passes`` (span, centre, speeds, holds, duration, rows),
  ``travel_rows``, ``force_channel``, ``moving_mass_kg``, ``piston_mass_kg``;
- ``end``: where the load was left, and the chambers' mean pressures there (``hold_p1_kpa``, ``hold_p2_kpa``);
- ``movement_test``: each check with its numbers; ``phases``; ``duration_s`` (rig time), ``log``.

`load_session` also reads ``pneutune-session/1`` files (before issue 22: no ``friction``, no hold pressures):
their `Session.friction` is None.  `check_session` refuses a session from another rig config, cylinder,
sample time or device unless forced; `self_tuning_init` turns it into the self-tuner's initial estimates.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from pathlib import Path

import numpy as np

from pneutune.ident import FrictionFit

#: The schema this module writes (issue 22: /2 adds ``friction``).
SESSION_FORMAT = "pneutune-session/2"
#: The schemas `load_session` reads: this one and the one before it.
SESSION_FORMATS_READ = ("pneutune-session/1", SESSION_FORMAT)
#: The self-tuner's forgetting factor the initial covariance is scaled for (its default, 0.98).
FORGETTING = 0.98


class Session(dict):
    """A loaded session file: its content as a dict (as written), with the friction fit as an object."""

    @property
    def friction(self) -> FrictionFit | None:
        """The commissioned friction law (`friction_fit`), or None: an older file, or a fit refused at
        commissioning (its ``friction.problem`` says why)."""
        return friction_fit(self)


def friction_fit(session: dict) -> FrictionFit | None:
    """The session's friction fit when it was usable (``friction.usable``), else None.  A ``friction.fit`` table
    that is not a whole `FrictionFit` (a field missing, unknown or of the wrong type) is a ValueError naming it."""
    table = session.get("friction")
    if not isinstance(table, dict) or not table.get("usable") or not isinstance(table.get("fit"), dict):
        return None
    raw = table["fit"]
    fields = {f.name: f for f in dataclasses.fields(FrictionFit)}
    missing = sorted(set(fields) - set(raw))
    unknown = sorted(set(raw) - set(fields))
    if missing or unknown:
        what = f"{missing[0]} missing" if missing else f"{unknown[0]} unknown"
        raise ValueError(f"session friction.fit: {what} (a FrictionFit has {', '.join(fields)})")
    values: dict[str, object] = {}
    for name, value in raw.items():
        kind = fields[name].type
        if name == "excitation_problem":
            if value is not None and not isinstance(value, str):
                raise ValueError(f"session friction.fit.excitation_problem = {value!r}: must be a string or null")
            values[name] = value
        elif kind == "bool":
            if not isinstance(value, bool):
                raise ValueError(f"session friction.fit.{name} = {value!r}: must be true or false")
            values[name] = value
        elif kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"session friction.fit.{name} = {value!r}: must be a whole number")
            values[name] = value
        else:  # a float; NaN is written as null
            if value is None:
                values[name] = math.nan
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                values[name] = float(value)
            else:
                raise ValueError(f"session friction.fit.{name} = {value!r}: must be a number or null")
    return FrictionFit(**values)  # type: ignore[arg-type]


def config_hash(config) -> str:
    """SHA-256 of the merged rig TOML (`RigConfig.raw`) as canonical JSON: which rig configuration this is."""
    text = json.dumps(config.raw, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def build_session(
    found: dict,
    *,
    config,
    params,
    cylinder: str,
    backend: str,
    device: dict,
    sample_time_s: float,
    checks: list,
    phases: list,
    log_path: str | None,
) -> dict:
    """The session file's content from what `Commissioner` found."""
    from pneutune import __version__

    rig_s = phases[-1].get("end_s", math.nan) if phases else math.nan
    return {
        "format": SESSION_FORMAT,
        "created_iso": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "created_unix_s": time.time(),
        "pneutune_version": __version__,
        "rig": {
            "cylinder": cylinder,
            "backend": backend,
            "sample_time_s": sample_time_s,
            "stroke_mm": params.stroke_mm,
            "supply_kpa": params.supply_kpa,
            "rig_config_sha256": config_hash(config),
            "rig_config_source": config.source,
            "device": device,
        },
        **found,
        "movement_test": checks,
        "phases": phases,
        "duration_s": rig_s,
        "log": log_path,
    }


def write_session(path: str | Path, session: dict) -> None:
    """Write `session` atomically (NaN as null)."""
    from pneutune.runtime.log import _write_json_atomic

    _write_json_atomic(Path(path), session)


def load_session(path: str | Path) -> Session:
    """Read and check the schema of a session file; ValueError / OSError naming the file and what is wrong."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise OSError(f"cannot read --session {p}: {exc.strerror or exc}") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"--session {p}: not valid JSON ({exc})") from None
    if not isinstance(data, dict) or data.get("format") not in SESSION_FORMATS_READ:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise ValueError(
            f"--session {p}: not a {' or '.join(SESSION_FORMATS_READ)} file (format {got!r}); "
            "write one with pneutune commission"
        )
    try:
        m = data["model"]
        for k in ("a1", "b2", "balance_kpa"):
            float(m[k])
        rig = data["rig"]
        float(rig["sample_time_s"])
        str(rig["rig_config_sha256"])
    except (KeyError, TypeError, ValueError):
        raise ValueError(
            f"--session {p}: model a1, b2, balance_kpa or rig sample_time_s, rig_config_sha256 missing or not numbers"
        ) from None
    session = Session(data)
    try:
        session.friction  # noqa: B018 - checked here, so a bad table is refused before anything moves
    except ValueError as exc:
        raise ValueError(f"--session {p}: {exc}") from None
    return session


def check_session(
    session: dict, path, *, config, cylinder: str, sample_time_s: float, force: bool = False
) -> list[str]:
    """Refuse (ValueError, one line) a session from another rig config, cylinder or sample time unless `force`.

    Returns the differences that `force` let through (for the sidecar).
    """
    rig = session["rig"]
    diffs = []
    if rig.get("rig_config_sha256") != config_hash(config):
        diffs.append(
            f"it was commissioned with another rig config ({rig.get('rig_config_source')}, sha256 "
            f"{str(rig.get('rig_config_sha256'))[:12]}; this one {config.source}, {config_hash(config)[:12]})"
        )
    if rig.get("cylinder") != cylinder:
        diffs.append(f"it is for the {rig.get('cylinder')} cylinder, not {cylinder}")
    if not math.isclose(float(rig["sample_time_s"]), sample_time_s, rel_tol=1e-9, abs_tol=1e-12):
        diffs.append(
            f"its sample time is {float(rig['sample_time_s']):g} s, this run's {sample_time_s:g} s (b2 scales with T^2)"
        )
    if diffs and not force:
        raise ValueError(f"--session {path}: {diffs[0]}; commission this rig again or pass --force")
    return diffs


def check_device(session: dict, device: dict, path, *, force: bool = False) -> str | None:
    """Refuse (ValueError) a session of another device (serial number) unless `force`; the difference or None."""
    want = (session["rig"].get("device") or {}).get("serial_number")
    got = (device or {}).get("serial_number")
    if want is None and got is None:
        return None
    if want != got:
        why = f"it was commissioned on device serial {want}, this is serial {got}"
        if not force:
            raise ValueError(f"--session {path}: {why}; commission this rig again or pass --force")
        return why
    return None


def session_model(session: dict, sample_time_s: float):
    """The session's model as an `IntegratingModel` (for a fixed pole placement)."""
    from pneutune.ident import IntegratingModel

    m = session["model"]
    a1, b2, bal = float(m["a1"]), float(m["b2"]), float(m["balance_kpa"])
    return IntegratingModel(
        a1=a1,
        b2=b2,
        d=-b2 * bal,
        balance_kpa=bal,
        residual_std=float(m.get("residual_std_mm") or math.nan),
        sample_time=sample_time_s,
    )


def self_tuning_init(session: dict) -> dict:
    """Keyword arguments of `SelfTuningController` that start it from the session: a1_0, b2_0, balance0_kpa,
    covariance0.

    The covariance is the fit's information over one forgetting window, 1 / (1 - 0.98) = 50 samples (what the
    estimator would hold after such a window of data like the identification travel's), as RLS keeps
    P = (sum of phi phi^T)^-1 without the noise variance; when it is missing or not positive definite the
    self-tuner's default is kept.
    """
    m = session["model"]
    out: dict[str, float | np.ndarray] = {
        "a1_0": float(m["a1"]),
        "b2_0": float(m["b2"]),
        "balance0_kpa": float(m["balance_kpa"]),
    }
    cov = m.get("theta_covariance")
    sigma = m.get("residual_std_mm")
    rows = m.get("rows")
    try:
        c = np.array(cov, dtype=float)
        info = np.linalg.inv(c) * float(sigma) ** 2 / float(rows)  # sum phi phi^T per row
        p0 = np.linalg.inv(info * (1.0 / (1.0 - FORGETTING)))
        p0 = 0.5 * (p0 + p0.T)
        if p0.shape == (3, 3) and np.all(np.isfinite(p0)) and np.all(np.linalg.eigvalsh(p0) > 0):
            out["covariance0"] = p0
    except (TypeError, ValueError, np.linalg.LinAlgError):
        pass
    return out


def guard_device(backend, session: dict, path, *, force: bool, diffs: list) -> None:
    """Make `backend`'s configure refuse (DeviceCheckError, before anything is armed) a device other than the
    session's."""
    from pneutune.runtime.backends import DeviceCheckError

    inner = backend._on_configure

    def configure() -> None:
        inner()
        try:
            why = check_device(session, getattr(backend, "device_info", {}), path, force=force)
        except ValueError as exc:
            backend._on_cleanup()
            raise DeviceCheckError(str(exc)) from None
        if why:
            diffs.append(why)

    backend._on_configure = configure
