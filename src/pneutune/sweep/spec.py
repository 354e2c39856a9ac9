"""The sweep spec: TOML in, a checked plain dict out, and the plant of each run drawn from it.

docs/sweeps.md describes the format with an example; `parse_spec` checks every key and value
and raises `ConfigError` naming the key and the value (``[plant.mass_kg] low = 'x': expected a
number``).  The checked spec is a plain, JSON-able dict (`SweepSpec.data`): it is what the
workers receive, with a run index, and what ``DIR/spec.json`` holds.

Seeds: run (plant) i draws from ``numpy.random.SeedSequence(seed).spawn(runs)[i]`` (built
directly as ``SeedSequence(seed, spawn_key=(i,))``, the same object, so a run's draws do not
depend on how many runs there are).  That child spawns two: the first seeds the plant's
draws, one stream per parameter (keyed by the parameter's name, so adding a parameter to a
spec leaves the others' draws alone); the second gives the rig's noise seed.  Every controller
of the spec runs on the same plant and the same noise for a given i.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import re
import tomllib
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from pneutune.errors import ConfigError, did_you_mean
from pneutune.metrics import SPECS, Spec
from pneutune.reference import parse_reference, reference_span_mm
from pneutune.rig.params import FRICTION_FIELDS, PRESETS, RigParams

#: Version of the checked spec's layout (stored in spec.json).
FORMAT = 1
#: Distributions of a plant parameter.
DISTRIBUTIONS = ("uniform", "loguniform", "choice", "fixed")
#: [sweep] keys that change how a study runs or is shown, not its rows: a study may resume with
#: other values (more runs extend it).
EXECUTION_KEYS = ("runs", "batch_size", "chunk_size", "map")
_SWEEP_DEFAULTS = {
    "runs": 100,
    "seed": 0,
    "duration_s": 30.0,
    "settle_s": 10.0,
    "map": [],
    "batch_size": 32,
    "chunk_size": 0,
    "impl": "python",
}
#: [sweep] impl: the Python loop (numba twin, Python controllers) or the whole loop in C (issue 27: the C twin and
#: the controllers' C ports; a controller without one, PID, runs in the Python loop over the C twin).
IMPLS = ("python", "c")
#: RigParams field -> its annotation as text ("float", "int", "bool": the module has postponed annotations).
_FIELD_TYPES = {f.name: cast(str, f.type) for f in dataclasses.fields(RigParams) if f.name != "name"}
#: Plant entries that are not RigParams fields: the base preset, the transport delay (samples) and the
#: friction scale.
PLANT_EXTRAS = ("cylinder", "delay_samples", "friction_scale")
_LABEL = re.compile(r"^[A-Za-z0-9_.+][A-Za-z0-9_.+-]*$")


def _show(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    s = v.isoformat() if hasattr(v, "isoformat") else repr(v)  # TOML dates and times as written
    return s if len(s) <= 60 else s[:57] + "..."


def _key(k) -> str:
    """A key as an error message shows it: bare when plain, quoted when it holds spaces or control characters
    (a message is one line, whatever the TOML's keys)."""
    k = str(k)
    return k if k and k.isprintable() and not any(c.isspace() for c in k) else repr(k)


class _Where:
    """Builds the error messages: the source file, the table, the key and the value."""

    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, table: str, key: str | None, value, why: str) -> ConfigError:
        head = f"[{table}]" if key is None else f"[{table}] {_key(key)} = {_show(value)}"
        return ConfigError(f"{self.source}: {head}: {why}")

    def table(self, obj, table: str, allowed: tuple[str, ...] | None) -> dict:
        if not isinstance(obj, dict):
            raise ConfigError(f"{self.source}: [{table}] = {_show(obj)}: expected a table")
        if allowed is not None:
            for k in obj:
                if k not in allowed:
                    raise ConfigError(
                        f"{self.source}: [{table}] {_key(k)}: unknown key{did_you_mean(k, allowed)}; "
                        f"expected one of {', '.join(allowed)}"
                    )
        return obj

    def number(self, table, key, v, *, lo=None, lo_open=False) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(table, key, v, "expected a number")
        v = float(v)
        if not math.isfinite(v):
            raise self.error(table, key, v, "expected a finite number")
        if lo is not None and (v <= lo if lo_open else v < lo):
            raise self.error(table, key, v, f"expected a number {'>' if lo_open else '>='} {lo:g}")
        return v

    def whole(self, table, key, v, *, lo=0) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(table, key, v, f"expected a whole number >= {lo}")
        if v < lo:
            raise self.error(table, key, v, f"expected a whole number >= {lo}")
        return int(v)

    def string(self, table, key, v) -> str:
        if not isinstance(v, str):
            raise self.error(table, key, v, "expected a string")
        return v


# --- the spec -----------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep spec: `data` is the plain dict workers receive (see the module docstring)."""

    data: dict  #: the checked spec, JSON-able
    source: str = "<spec>"  #: where it came from (for messages)
    text: str | None = None  #: the TOML text, when parsed from one

    @property
    def runs(self) -> int:
        """Number of plants (runs per controller)."""
        return int(self.data["sweep"]["runs"])

    @property
    def labels(self) -> list[str]:
        """The controllers' labels, in spec order."""
        return [c["label"] for c in self.data["controllers"]]

    def with_runs(self, runs: int) -> SweepSpec:
        """The same spec with another number of runs (the rows of runs 0..n-1 do not change)."""
        if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
            raise ConfigError(f"--runs must be a whole number >= 1, got {runs!r}")
        data = copy.deepcopy(self.data)
        data["sweep"]["runs"] = runs
        return SweepSpec(data, self.source, self.text)

    def identity(self) -> dict:
        """What decides the rows: the spec without its execution keys (`EXECUTION_KEYS`)."""
        data = copy.deepcopy(self.data)
        for k in EXECUTION_KEYS:
            data["sweep"].pop(k, None)
        if data["sweep"].get("impl", "python") == "python":  # a study from before [sweep] impl existed resumes
            data["sweep"].pop("impl", None)
        return data

    def to_json(self) -> str:
        """`data` as JSON (what spec.json holds)."""
        return json.dumps(self.data, indent=2, sort_keys=True)


def load_spec(path) -> SweepSpec:
    """Read and check a sweep spec TOML file; ConfigError names the key and the value."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read sweep spec {path}: {getattr(exc, 'strerror', None) or exc}") from None
    return parse_spec(text, source=str(path))


def parse_spec(spec, source: str = "<spec>") -> SweepSpec:
    """Check a spec given as TOML text, a dict (the TOML's tables) or a `SweepSpec`.

    A dict already checked (``format`` key, as in spec.json) is checked again all the same.
    """
    if isinstance(spec, SweepSpec):
        return spec
    text = None
    if isinstance(spec, str):
        text = spec
        try:
            spec = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{source}: not valid TOML: {exc}") from None
    if not isinstance(spec, dict):
        raise ConfigError(f"{source}: expected a TOML document (a table), got {type(spec).__name__}")
    w = _Where(source)
    top = w.table(spec, "top level", ("format", "sweep", "plant", "reference", "controllers", "spec"))
    if "format" in top and top["format"] != FORMAT:
        raise w.error("top level", "format", top["format"], f"this pneutune reads format {FORMAT}")
    plant = _check_plant(w, top.get("plant", {}))
    cylinders = plant["cylinder"]["values"]
    data = {
        "format": FORMAT,
        "sweep": _check_sweep(w, top.get("sweep", {}), plant),
        "plant": plant,
        "reference": _check_reference(w, top.get("reference", "square:5@0.25"), cylinders),
        "controllers": _check_controllers(w, top.get("controllers")),
        "spec": _check_thresholds(w, top.get("spec", {})),
    }
    return SweepSpec(data, source, text)


def _check_sweep(w: _Where, obj, plant: dict) -> dict:
    t = w.table(obj, "sweep", tuple(_SWEEP_DEFAULTS))
    out: dict[str, Any] = dict(_SWEEP_DEFAULTS)
    for k in ("runs", "batch_size"):
        if k in t:
            out[k] = w.whole("sweep", k, t[k], lo=1)
    for k in ("seed", "chunk_size"):
        if k in t:
            out[k] = w.whole("sweep", k, t[k], lo=0)
    if "duration_s" in t:
        out["duration_s"] = w.number("sweep", "duration_s", t["duration_s"], lo=0.0, lo_open=True)
    if "settle_s" in t:
        out["settle_s"] = w.number("sweep", "settle_s", t["settle_s"], lo=0.0)
    if out["settle_s"] >= out["duration_s"]:
        raise w.error("sweep", "settle_s", out["settle_s"], f"must be shorter than duration_s = {out['duration_s']:g}")
    if "map" in t:
        m = t["map"]
        if not (isinstance(m, list) and len(m) in (0, 2) and all(isinstance(x, str) for x in m)):
            raise w.error("sweep", "map", m, "expected two plant parameter names, e.g. ['mass_kg', 'sample_time']")
        for x in m:
            if x not in plant:
                raise w.error("sweep", "map", m, f"{x!r} is not a parameter of [plant]; choose from {', '.join(plant)}")
        out["map"] = list(m)
    if "impl" in t:
        v = t["impl"]
        if v not in IMPLS:
            raise w.error("sweep", "impl", v, f"expected one of {', '.join(repr(x) for x in IMPLS)}")
        out["impl"] = v
    return out


def _check_plant(w: _Where, obj) -> dict:
    t = w.table(obj, "plant", None)
    out: dict[str, dict] = {}
    cyl = t.get("cylinder", "airpel")
    out["cylinder"] = _check_dist(w, "cylinder", cyl, "cylinder")
    cylinders = out["cylinder"]["values"]
    for name, v in t.items():
        if name == "cylinder":
            continue
        if name == "delay_samples":
            kind = "delay"
        elif name == "friction_scale":
            kind = "factor"
        elif name in _FIELD_TYPES:
            kind = _FIELD_TYPES[name]
        else:
            raise ConfigError(
                f"{w.source}: [plant] {_key(name)}: unknown parameter"
                f"{did_you_mean(name, ('cylinder', *PLANT_EXTRAS, *_FIELD_TYPES))}; choose cylinder, delay_samples, "
                f"friction_scale or a RigParams field ({', '.join(_FIELD_TYPES)})"
            )
        d = _check_dist(w, name, v, kind)
        if kind in ("float", "int", "bool"):
            _check_params_accept(w, name, d, cylinders)
        if kind == "factor":
            _check_friction_accept(w, d, cylinders)
        out[name] = d
    out.setdefault("delay_samples", {"dist": "fixed", "value": 0, "scale": False})
    return out


def _check_dist(w: _Where, name: str, v, kind: str) -> dict:
    """One plant parameter's distribution, normalised to {dist, low/high | values/weights | value, scale}."""
    table = f"plant.{_key(name)}"
    if not isinstance(v, dict):  # a bare value: fixed
        v = {"dist": "fixed", "value": v}
    allowed = ("dist", "low", "high", "values", "weights", "value", "scale")
    t = w.table(v, table, allowed)
    dist = t.get("dist")
    if dist not in DISTRIBUTIONS:
        raise w.error(table, "dist", dist, f"expected one of {', '.join(DISTRIBUTIONS)}")
    scale = t.get("scale", False)
    if not isinstance(scale, bool):
        raise w.error(table, "scale", scale, "expected true or false")
    if scale and kind == "factor":
        raise w.error(table, "scale", scale, f"{name} is a factor already (on the run's friction values)")
    if scale and kind != "float":
        raise w.error(table, "scale", scale, f"{name} is not a real-valued RigParams field; it cannot be scaled")
    need = {"uniform": ("low", "high"), "loguniform": ("low", "high"), "choice": ("values",), "fixed": ("value",)}[dist]
    extra = {"choice": ("weights",)}.get(dist, ())
    for k in t:
        if k not in need + extra + ("dist", "scale"):
            raise w.error(table, k, t[k], f"not a key of dist = {dist!r} (it takes {', '.join(need + extra)})")
    for k in need:
        if k not in t:
            raise ConfigError(f"{w.source}: [{table}] dist = {dist!r}: missing key {k}")
    out: dict = {"dist": dist, "scale": scale}
    if dist in ("uniform", "loguniform"):
        out.update(_check_range(w, table, name, t, dist, kind))
    elif dist == "choice":
        out.update(_check_choice(w, table, t, kind))
    else:
        out["value"] = _check_value(w, table, "value", t["value"], kind)
    if kind == "cylinder" and dist != "choice":  # one shape for the cylinder: a choice
        out = {"dist": "choice", "values": [out["value"]], "weights": [1.0], "scale": False}
    return out


def _check_range(w: _Where, table: str, name: str, t: dict, dist: str, kind: str) -> dict:
    """low and high of a uniform or loguniform distribution (a real-valued field; loguniform: low > 0)."""
    if kind not in ("float", "factor"):
        raise w.error(table, "dist", dist, f"{name} takes whole values or names: use choice or fixed")
    lo = (
        w.number(table, "low", t["low"], lo=0.0, lo_open=True)
        if dist == "loguniform"
        else w.number(table, "low", t["low"], lo=0.0 if kind == "factor" else None)
    )
    hi = w.number(table, "high", t["high"])
    if hi < lo:
        raise w.error(table, "high", t["high"], f"must be >= low = {_show(t['low'])}")
    return {"low": lo, "high": hi}


def _check_choice(w: _Where, table: str, t: dict, kind: str) -> dict:
    """values and weights of a choice (weights default equal; normalised to sum 1)."""
    vals = t["values"]
    if not isinstance(vals, list) or not vals:
        raise w.error(table, "values", vals, "expected a non-empty array")
    values = [_check_value(w, table, "values", x, kind) for x in vals]
    weights = t.get("weights")
    if weights is None:
        return {"values": values, "weights": [1.0 / len(vals)] * len(vals)}
    if not isinstance(weights, list) or len(weights) != len(vals):
        raise w.error(table, "weights", weights, f"expected an array of {len(vals)} numbers, one per value")
    ws = [w.number(table, "weights", x, lo=0.0) for x in weights]
    if not sum(ws) > 0:
        raise w.error(table, "weights", weights, "expected weights with a positive sum")
    return {"values": values, "weights": [x / sum(ws) for x in ws]}


def _check_value(w: _Where, table: str, key: str, v, kind: str):
    if kind == "cylinder":
        if not isinstance(v, str) or v not in PRESETS:
            raise w.error(table, key, v, f"expected a cylinder preset: {' or '.join(PRESETS)}")
        return v
    if kind == "delay":
        return w.whole(table, key, v, lo=0)
    if kind == "factor":
        return w.number(table, key, v, lo=0.0)
    if kind == "int":
        return w.whole(table, key, v, lo=1)
    if kind == "bool":
        if not isinstance(v, bool):
            raise w.error(table, key, v, "expected true or false")
        return v
    return w.number(table, key, v)


def _check_params_accept(w: _Where, name: str, d: dict, cylinders: list[str]) -> None:
    """Each extreme of the distribution must make a valid RigParams on every base cylinder."""
    table = f"plant.{_key(name)}"
    if d["dist"] in ("uniform", "loguniform"):
        probes = [("low", d["low"]), ("high", d["high"])]
    elif d["dist"] == "choice":
        probes = [("values", x) for x in d["values"]]
    else:
        probes = [("value", d["value"])]
    for cyl in cylinders:
        base = PRESETS[cyl]
        for key, x in probes:
            v = x * getattr(base, name) if d["scale"] else x
            try:
                dataclasses.replace(base, **{name: v})
            except ValueError as exc:
                raise w.error(table, key, x, f"{exc} (on {cyl})") from None


def _check_friction_accept(w: _Where, d: dict, cylinders: list[str]) -> None:
    """Each extreme of `friction_scale` must make a valid RigParams on every base cylinder."""
    probes = {"uniform": ("low", "high"), "loguniform": ("low", "high")}.get(d["dist"])
    pairs = [(k, d[k]) for k in probes] if probes else [("values", x) for x in d.get("values", [d.get("value")])]
    for cyl in cylinders:
        for key, x in pairs:
            try:
                scale_friction(PRESETS[cyl], x)
            except ValueError as exc:
                raise w.error("plant.friction_scale", key, x, f"{exc} (on {cyl})") from None


def scale_friction(params: RigParams, factor: float) -> RigParams:
    """`params` with its Coulomb and breakaway friction (levels and pressure slopes, `FRICTION_FIELDS`) times
    `factor`: the sweep's ``friction_scale`` (issue 22's envelope, friction x0.5-x2)."""
    return dataclasses.replace(params, **{f: factor * getattr(params, f) for f in FRICTION_FIELDS})


def _check_reference(w: _Where, obj, cylinders: list[str]) -> dict:
    if isinstance(obj, (str, list)):
        obj = {"default": obj}
    t = w.table(obj, "reference", ("default",) + tuple(PRESETS))
    out = {}
    for cyl in PRESETS:
        key = cyl if cyl in t else "default"
        v = t.get(key, "square:5@0.25")
        specs = v if isinstance(v, list) else [v]
        if not specs:
            raise w.error("reference", key, v, "expected a reference spec or a non-empty array of them")
        checked = []
        for s in specs:
            if not isinstance(s, str):
                raise w.error("reference", key, v, "expected a reference spec such as 'square:5@0.25'")
            try:
                ref = parse_reference(_spec_path(w, s))
            except ValueError as exc:
                raise w.error("reference", key, s, str(exc)) from None
            params = PRESETS[cyl]
            lo, hi = reference_span_mm(ref)
            reach = f"+- {hi:g} mm" if lo == -hi else f"{lo:+g}..{hi:+g} mm"
            if cyl in cylinders and not (-params.mid_stroke_mm < lo and hi < params.mid_stroke_mm):
                raise w.error(
                    "reference",
                    key,
                    s,
                    f"{params.mid_stroke_mm:g} mm {reach} leaves the {params.stroke_mm:g} mm stroke of {cyl}",
                )
            checked.append(ref.spec())
        out[cyl] = checked
    return out


def _spec_path(w: _Where, spec: str) -> str:
    """A ``csv:PATH`` reference with a relative PATH resolved against the spec file's directory (the
    checked spec then names the file absolutely, so every worker reads the same one)."""
    kind, sep, rest = spec.strip().partition(":")
    if not sep or kind.lower() != "csv" or not rest.strip():
        return spec
    path = Path(rest.strip())
    src = Path(w.source)
    if not path.is_absolute() and src.is_file():
        path = src.parent / path
    return f"csv:{path.resolve()}"


def _check_controllers(w: _Where, obj) -> list[dict]:
    from pneutune.factory import CONTROLLERS

    if obj is None:
        raise ConfigError(f"{w.source}: [[controllers]]: missing; name at least one, e.g. [[controllers]] name = 'p'")
    if not isinstance(obj, list) or not obj:
        raise ConfigError(f"{w.source}: controllers = {_show(obj)}: expected an array of tables ([[controllers]])")
    out, labels = [], set()
    for i, c in enumerate(obj, 1):
        table = f"controllers #{i}"
        if isinstance(c, str):
            c = {"name": c}
        c = w.table(c, table, ("name", "label", "args"))
        if "name" not in c:
            raise ConfigError(f"{w.source}: [{table}]: missing key name; choose from {', '.join(CONTROLLERS)}")
        name = w.string(table, "name", c["name"])
        if name not in CONTROLLERS:
            raise w.error(
                table,
                "name",
                name,
                f"unknown controller{did_you_mean(name, CONTROLLERS)}; choose from {', '.join(CONTROLLERS)}",
            )
        label = w.string(table, "label", c.get("label", name))
        if not _LABEL.match(label):
            raise w.error(table, "label", label, "use letters, digits and . _ + - (not first)")
        if label in labels:
            raise w.error(table, "label", label, "used twice; give each [[controllers]] entry its own label")
        labels.add(label)
        args = w.table(c.get("args", {}), f"{table}.args", None)
        _check_plain(w, f"{table}.args", args)
        out.append({"name": name, "label": label, "args": copy.deepcopy(args)})
    return out


def _check_plain(w: _Where, table: str, obj) -> None:
    """Controller arguments must be plain data (numbers, strings, booleans, arrays, tables): the check of
    `pneutune.controller_args.check_plain`, the one `--controller-args` gets."""
    from pneutune.controller_args import check_plain

    check_plain(table, obj, w.error)


def _check_thresholds(w: _Where, obj) -> dict:
    names = tuple(f.name for f in dataclasses.fields(Spec))
    t = w.table(obj, "spec", names + tuple(PRESETS))
    common = {k: t[k] for k in names if k in t}
    out = {}
    for cyl in PRESETS:
        over = w.table(t.get(cyl, {}), f"spec.{cyl}", names)
        fields = dataclasses.asdict(SPECS.get(cyl, Spec()))
        for table, src in (("spec", common), (f"spec.{cyl}", over)):
            for k, v in src.items():
                fields[k] = w.number(table, k, v, lo=0.0) if not (isinstance(v, float) and v == math.inf) else v
        out[cyl] = fields
    return out


def spec_for(data: dict, cylinder: str) -> Spec:
    """The classification thresholds of a checked spec for one cylinder."""
    return Spec(**data["spec"][cylinder])


# --- the plant of one run -------------------------------------------------------------------


@dataclass(frozen=True)
class PlantSample:
    """What run `plant_id` of a spec draws: the base cylinder, the parameters, delay, reference, seed."""

    plant_id: int
    cylinder: str
    values: dict  #: RigParams field -> value (absolute, after scaling)
    factors: dict  #: scaled RigParams field -> its factor on the preset's value
    delay_samples: int
    reference: str
    seed: int  #: the rig's noise seed
    friction_scale: float = 1.0  #: factor on the Coulomb and breakaway friction (`FRICTION_FIELDS`), after `values`

    def params(self) -> RigParams:
        """The run's RigParams: the cylinder's preset with `values` replaced, then its friction times
        `friction_scale` (ValueError if invalid)."""
        params = dataclasses.replace(PRESETS[self.cylinder], **self.values)
        return params if self.friction_scale == 1.0 else scale_friction(params, self.friction_scale)


def _stream(ss: np.random.SeedSequence, name: str) -> np.random.Generator:
    return np.random.default_rng(
        np.random.SeedSequence(ss.entropy, spawn_key=ss.spawn_key + (zlib.crc32(name.encode()),))
    )


def _draw(d: dict, rng: np.random.Generator):
    if d["dist"] == "uniform":
        return float(rng.uniform(d["low"], d["high"]))
    if d["dist"] == "loguniform":
        return float(math.exp(rng.uniform(math.log(d["low"]), math.log(d["high"]))))
    if d["dist"] == "choice":
        return d["values"][int(rng.choice(len(d["values"]), p=d["weights"]))]
    return d["value"]


def run_seed_sequence(master_seed: int, plant_id: int) -> np.random.SeedSequence:
    """``SeedSequence(master_seed).spawn(n)[plant_id]`` for any n > plant_id."""
    return np.random.SeedSequence(master_seed, spawn_key=(plant_id,))


def sample_plant(data: dict, plant_id: int) -> PlantSample:
    """Draw run `plant_id`'s plant from a checked spec (`SweepSpec.data`); the same for every controller."""
    plant_ss, noise_ss = run_seed_sequence(data["sweep"]["seed"], plant_id).spawn(2)
    plant = data["plant"]
    cylinder = _draw(plant["cylinder"], _stream(plant_ss, "cylinder"))
    base = PRESETS[cylinder]
    values, factors = {}, {}
    for name, d in plant.items():
        if name in PLANT_EXTRAS:
            continue
        v = _draw(d, _stream(plant_ss, name))
        if d["scale"]:
            factors[name] = v
            v = v * getattr(base, name)
        values[name] = v
    delay = int(_draw(plant["delay_samples"], _stream(plant_ss, "delay_samples")))
    friction = plant.get("friction_scale")  # absent from older specs: their draws and rows stay as they were
    scale = 1.0 if friction is None else float(_draw(friction, _stream(plant_ss, "friction_scale")))
    refs = data["reference"][cylinder]
    reference = refs[int(_stream(plant_ss, "reference").integers(len(refs)))] if len(refs) > 1 else refs[0]
    seed = int(noise_ss.generate_state(1, np.uint32)[0])
    return PlantSample(plant_id, cylinder, values, factors, delay, reference, seed, scale)
