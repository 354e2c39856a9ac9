"""The sweep spec: checked values, errors that name the key, and no traceback on any malformed TOML."""

import copy
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from _sweep_specs import QUICK
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pneutune.errors import ConfigError
from pneutune.rig import AIRPEL, LIP_SEAL
from pneutune.sweep import load_spec, parse_spec, sample_plant
from pneutune.sweep.spec import run_seed_sequence


def test_the_shipped_specs_parse():
    for name in ("envelope", "quick", "envelope-lipseal"):
        spec = load_spec(Path(__file__).parents[2] / "examples" / "sweeps" / f"{name}.toml")
        assert spec.runs >= 1 and spec.labels


def test_defaults_and_normal_forms():
    s = parse_spec(QUICK)
    assert s.runs == 4 and s.labels == ["p", "p-soft"]
    assert s.data["plant"]["cylinder"] == {
        "dist": "choice",
        "values": ["airpel", "lip-seal"],
        "weights": [0.5, 0.5],
        "scale": False,
    }
    assert s.data["reference"]["lip-seal"] == ["square:5@0.5", "square:15@0.5"]
    assert s.data["spec"]["airpel"]["max_steady_error_mm"] == 0.2
    assert s.data["spec"]["lip-seal"]["max_steady_error_mm"] == 1.0
    s2 = parse_spec(QUICK + "\n[spec]\nmax_overshoot_pct = 50\n[spec.lip-seal]\nmax_steady_error_mm = 2\n")
    assert s2.data["spec"]["airpel"]["max_overshoot_pct"] == 50.0
    assert s2.data["spec"]["lip-seal"]["max_steady_error_mm"] == 2.0


@pytest.mark.parametrize(
    "edit, message",
    [
        ("[plant.mass_kg]\ndist = 'uniform'\nlow = 'x'\nhigh = 3", "[plant.mass_kg] low = 'x': expected a number"),
        ("[plant.mass_kg]\ndist = 'uniform'\nlow = 4\nhigh = 3", "[plant.mass_kg] high = 3: must be >= low = 4"),
        ("[plant.mass_kg]\ndist = 'gauss'\nlow = 1\nhigh = 3", "[plant.mass_kg] dist = 'gauss': expected one of"),
        (
            "[plant.mass_kg]\ndist = 'uniform'\nlow = -1\nhigh = 3",
            "[plant.mass_kg] low = -1.0: RigParams.mass_kg must be > 0",
        ),
        ("[plant.mass_kg]\ndist = 'loguniform'\nlow = 0\nhigh = 3", "[plant.mass_kg] low = 0.0: expected a number > 0"),
        ("[plant.mass_kg]\ndist = 'uniform'\nhigh = 3", "[plant.mass_kg] dist = 'uniform': missing key low"),
        ("[plant]\nmass = 3", "[plant] mass: unknown parameter (did you mean 'mass_kg'?)"),
        ("[plant]\nsubsteps = { dist = 'uniform', low = 10, high = 20 }", "[plant.substeps] dist = 'uniform'"),
        ("[plant]\ncylinder = 'steel'", "[plant.cylinder] value = 'steel': expected a cylinder preset"),
        ("[plant]\ndelay_samples = -1", "[plant.delay_samples] value = -1: expected a whole number >= 0"),
        ("[plant]\nfriction_scale = -1", "[plant.friction_scale] value = -1.0: expected a number >= 0"),
        (
            "[plant]\nfriction_scale = { dist = 'uniform', low = -0.5, high = 2 }",
            "[plant.friction_scale] low = -0.5: expected a number >= 0",
        ),
        (
            "[plant]\nfriction_scale = { dist = 'loguniform', low = 0.5, high = 2, scale = true }",
            "[plant.friction_scale] scale = true: friction_scale is a factor already",
        ),
        ("[plant]\nfriction_scale = 'x'", "[plant.friction_scale] value = 'x': expected a number"),
        (
            "[plant]\nstribeck_velocity_mm_s = { dist = 'uniform', low = 0, high = 20 }",
            "[plant.stribeck_velocity_mm_s] low = 0.0: RigParams.stribeck_velocity_mm_s must be > 0",
        ),
        ("[sweep]\nruns = 0", "[sweep] runs = 0: expected a whole number >= 1"),
        ("[sweep]\nsettle_s = 40", "[sweep] settle_s = 40.0: must be shorter than duration_s = 30"),
        ("[sweep]\nrunz = 3", "[sweep] runz: unknown key (did you mean 'runs'?)"),
        ("[sweep]\nimpl = 'numba'", "[sweep] impl = 'numba': expected one of 'python', 'c'"),
        (
            "[sweep]\nmap = ['mass_kg', 'nope']\n[plant]\nmass_kg = 3",
            "[sweep] map = ['mass_kg', 'nope']: 'nope' is not a parameter of [plant]",
        ),
        (
            "reference = 'square:30@0.25'",
            "[reference] default = 'square:30@0.25': 19 mm +- 30 mm leaves the 38 mm stroke",
        ),
        ("reference = 'wobble:3'", "[reference] default = 'wobble:3': reference 'wobble:3': expected"),
        (
            "reference = 'moves:+10,+10@100,2000'",
            "[reference] default = 'moves:+10,+10@100,2000': 19 mm +0..+20 mm leaves the 38 mm stroke",
        ),
        (
            "reference = 'move:10@100,-5'",
            "[reference] default = 'move:10@100,-5': reference 'move:10@100,-5': the acceleration A must be",
        ),
        ("reference = 'csv:nowhere.csv'", "[reference] default = 'csv:nowhere.csv': reference 'csv:"),
        ("[spec]\nmax_overshoot_pct = 'lots'", "[spec] max_overshoot_pct = 'lots': expected a number"),
    ],
)
def test_errors_name_the_key_and_the_value(edit, message):
    text = edit + "\n[[controllers]]\nname = 'p'\n"
    with pytest.raises(ConfigError) as exc:
        parse_spec(text, source="s.toml")
    assert str(exc.value).startswith("s.toml: ") and message in str(exc.value), str(exc.value)


def test_controller_entries_are_checked():
    with pytest.raises(ConfigError, match=r"\[\[controllers\]\]: missing"):
        parse_spec("[sweep]\nruns = 2\n")
    with pytest.raises(
        ConfigError,
        match=r"\[controllers #1\] name = 'pi': unknown controller \(did you mean 'pid'\?\); choose from p, ",
    ):
        parse_spec("[[controllers]]\nname = 'pi'\n")
    with pytest.raises(ConfigError, match=r"\[controllers #2\] label = 'p': used twice"):
        parse_spec("[[controllers]]\nname = 'p'\n[[controllers]]\nname = 'p'\n")
    with pytest.raises(ConfigError, match=r"\[controllers #1.args\] when = 1979-05-27"):
        parse_spec("[[controllers]]\nname = 'p'\nargs = { when = 1979-05-27 }\n")


def test_seeds_come_from_seed_sequence_spawn():
    for i in (0, 3, 17):
        spawned = np.random.SeedSequence(7).spawn(20)[i]
        direct = run_seed_sequence(7, i)
        assert (spawned.generate_state(4) == direct.generate_state(4)).all()


def test_plants_are_drawn_within_the_spec_and_reproducibly():
    s = parse_spec(QUICK)
    plants = [sample_plant(s.data, i) for i in range(40)]
    assert [p.seed for p in plants] == [sample_plant(s.data, i).seed for i in range(40)]
    assert {p.cylinder for p in plants} == {"airpel", "lip-seal"}
    assert {p.delay_samples for p in plants} == {0, 1}
    for p in plants:
        assert 2.0 <= p.values["mass_kg"] <= 6.0
        f = p.factors["sonic_conductance_dm3_s_bar"]
        base = {"airpel": AIRPEL, "lip-seal": LIP_SEAL}[p.cylinder].sonic_conductance_dm3_s_bar
        assert 0.5 <= f <= 2.0 and p.values["sonic_conductance_dm3_s_bar"] == pytest.approx(f * base)
        assert p.reference in (["square:5@0.5"] if p.cylinder == "airpel" else ["square:5@0.5", "square:15@0.5"])
        assert p.params().mass_kg == p.values["mass_kg"]
    # a parameter's draws do not move when another parameter is added to the spec
    more = parse_spec(
        QUICK.replace("[reference]", "supply_kpa = { dist = 'uniform', low = 500, high = 700 }\n\n[reference]")
    )
    assert [sample_plant(more.data, i).values["mass_kg"] for i in range(5)] == [p.values["mass_kg"] for p in plants[:5]]


# --- fuzzing: whatever the TOML, a ConfigError naming where, never a traceback -------------------

_scalars = st.one_of(
    st.integers(-5, 50),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.text(max_size=8),
    st.just("uniform"),
    st.just("airpel"),
    st.just("square:5@0.25"),
)
_values = st.recursive(
    _scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=6,
)


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


def _set(obj, path, value):
    for p in path[:-1]:
        obj = obj[p]
    obj[path[-1]] = value


_BASE = tomllib.loads(QUICK)
_ALL_PATHS = [p for p in _paths(_BASE) if p]


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(_ALL_PATHS), _values)
def test_any_mutated_value_is_accepted_or_named(path, value):
    doc = copy.deepcopy(_BASE)
    _set(doc, path, value)
    try:
        parse_spec(doc, source="f.toml")
    except ConfigError as exc:
        msg = str(exc)
        assert msg.startswith("f.toml: ") and "\n" not in msg
        named = [str(p) for p in path if isinstance(p, str)]
        # the message names the key changed or a table holding it (controllers by their number)
        assert any(n in msg for n in named) or "controllers" in msg, msg


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("[]{}=\"'.,#\n abcdeplantmass_kgsweepruns0123456789-:@")), max_size=80))
def test_any_text_is_accepted_or_refused_in_one_line(text):
    try:
        parse_spec(text, source="f.toml")
    except ConfigError as exc:
        assert str(exc).startswith("f.toml: ")


def test_inf_is_allowed_only_where_no_limit_makes_sense():
    s = parse_spec(QUICK + "\n[spec]\nmax_rms_error_mm = inf\n")
    assert s.data["spec"]["airpel"]["max_rms_error_mm"] == math.inf
    with pytest.raises(ConfigError, match=r"\[plant.mass_kg\] low = inf"):
        parse_spec(QUICK.replace("low = 2.0, high = 6.0", "low = inf, high = 6.0"))


def test_motion_profile_references(tmp_path):
    """Moves and CSV trajectories in a sweep spec; a relative CSV path is the spec file's neighbour."""
    (tmp_path / "traj.csv").write_text("time_s,position_mm\n0,0\n2,5\n4,-5\n")
    f = tmp_path / "s.toml"
    f.write_text(
        "[reference]\ndefault = ['move:10@100,2000', 'moves:+5,-5@100,2000,50000/0.5', 'csv:traj.csv']\n"
        "[[controllers]]\nname = 'p'\n"
    )
    s = load_spec(f)
    refs = s.data["reference"]["airpel"]
    assert refs[:2] == ["move:10@100,2000", "moves:+5,-5@100,2000,50000/0.5"]
    assert refs[2] == f"csv:{(tmp_path / 'traj.csv').resolve()}"
    from pneutune.reference import parse_reference

    assert parse_reference(refs[2])(3.0) == 0.0  # every worker reads the same file


def test_friction_scale_multiplies_coulomb_and_breakaway_and_leaves_older_specs_alone():
    """issue 22: friction_scale multiplies both levels and both pressure slopes of the run's plant; a spec without
    it draws the same plants as before (and its rows have no friction_scale column)."""
    from pneutune.sweep.worker import row_schema

    extra = "friction_scale = { dist = 'loguniform', low = 0.5, high = 2.0 }\nstribeck_velocity_mm_s = 12.5\n"
    with_f = parse_spec(QUICK.replace("[reference]", extra + "\n[reference]"))
    without = parse_spec(QUICK)
    assert "friction_scale" in row_schema(with_f.data).names
    assert "friction_scale" not in row_schema(without.data).names
    seen = []
    for i in range(20):
        a, b = sample_plant(with_f.data, i), sample_plant(without.data, i)
        assert b.friction_scale == 1.0 and a.values["mass_kg"] == b.values["mass_kg"] and a.seed == b.seed
        assert 0.5 <= a.friction_scale <= 2.0
        pa, pb = a.params(), b.params()
        for f in ("coulomb_n", "breakaway_n", "coulomb_n_per_kpa", "breakaway_n_per_kpa"):
            assert getattr(pa, f) == pytest.approx(a.friction_scale * getattr(pb, f))
        assert pa.stribeck_velocity_mm_s == 12.5 and pa.viscous_n_s_m == pb.viscous_n_s_m
        seen.append(a.friction_scale)
    assert min(seen) < 0.8 and max(seen) > 1.4


def test_friction_dimensions_added_to_the_shipped_envelope_keep_its_other_draws():
    """issue 22 item 3: envelope.toml (the example and the report's copy in pneutune/data, one text) with friction
    x0.5-x2 and a Stribeck velocity of 1-20 mm/s drawn on both cylinders judges the same plants otherwise (each
    dimension has its own random stream), so the friction's effect is measured plant by plant (docs/sweeps.md)."""
    root = Path(__file__).parents[2]
    text = (root / "examples" / "sweeps" / "envelope.toml").read_text()
    assert (root / "src" / "pneutune" / "data" / "envelope.toml").read_text() == text
    before = parse_spec(text)
    raw = tomllib.loads(text)
    raw["plant"]["friction_scale"] = {"dist": "loguniform", "low": 0.5, "high": 2.0}
    raw["plant"]["stribeck_velocity_mm_s"] = {"dist": "loguniform", "low": 1.0, "high": 20.0}
    spec = parse_spec(raw)
    cylinders, vs = set(), []
    for i in range(40):
        a, b = sample_plant(spec.data, i), sample_plant(before.data, i)
        assert {k: v for k, v in a.values.items() if k not in ("stribeck_velocity_mm_s", "friction_scale")} == {
            k: v for k, v in b.values.items() if k != "friction_scale"
        }
        assert 0.5 <= a.friction_scale <= 2.0 and b.friction_scale == 1.0
        vs.append(a.params().stribeck_velocity_mm_s)
        cylinders.add(a.params().name)
    assert cylinders == {"airpel", "lip-seal"} and 1.0 <= min(vs) < 3.0 and 8.0 < max(vs) <= 20.0


def test_impl_defaults_to_python_and_leaves_the_identity_of_older_studies_alone():
    text = QUICK
    s, c = parse_spec(text), parse_spec(text.replace("[sweep]", "[sweep]\nimpl = 'c'", 1))
    assert s.data["sweep"]["impl"] == "python" and c.data["sweep"]["impl"] == "c"
    assert "impl" not in s.identity()["sweep"]  # a study's spec.json from before the key resumes
    assert c.identity()["sweep"]["impl"] == "c"  # another loop: other rows, another study
