"""The rig TOML: the shipped default, merging, and malformed entries naming field and value."""

import pytest
from _runtime_helpers import run_cli

from pneutune.devices import FORCE, LVDT, PRESSURE, VY1100
from pneutune.errors import ConfigError
from pneutune.operating_point import ROD_GAIN
from pneutune.runtime.config import default_config_text, load_rig_config


def test_default_matches_the_datasheet_maps():
    cfg = load_rig_config()
    assert cfg.daq.port == 502 and cfg.daq.dac_registers == (1000, 1002)
    assert (cfg.daq.dac_min_v, cfg.daq.dac_max_v) == (0.0, 5.0)
    assert {r: s.ain for r, s in cfg.sensors.items()} == {"position": 0, "p1": 1, "p2": 2, "force": 3}
    for role, dev in (("position", LVDT), ("p1", PRESSURE), ("p2", PRESSURE), ("force", FORCE)):
        t = cfg.sensors[role].transducer()
        assert (t.lo, t.hi, t.v_lo, t.v_hi) == (dev.lo, dev.hi, dev.v_lo, dev.v_hi)
    r = cfg.regulators.regulator()
    assert r == VY1100 and (r.v_min, r.v_max, r.p_max_kpa) == (1.0, 5.0, 880.0)  # the shipped TOML = the device
    assert cfg.regulators.rod_gain == ROD_GAIN
    assert cfg.supervisor.overrun_policy == "warn"
    assert "[sensors.position]" in default_config_text()


def test_user_file_merges_over_the_default(tmp_path):
    p = tmp_path / "rig.toml"
    p.write_text("[daq]\nport = 5020\n[sensors.p1]\nain = 5\n[supervisor]\nstuck_samples = 7\n")
    cfg = load_rig_config(p)
    assert cfg.daq.port == 5020 and cfg.sensors["p1"].ain == 5 and cfg.supervisor.stuck_samples == 7
    assert cfg.sensors["p1"].hi == 600.0  # untouched keys keep the default
    assert cfg.max_ain == 5 and cfg.source == str(p)


@pytest.mark.parametrize(
    "text, field, value",
    [
        ("[daq]\nport = 'five'\n", "[daq] port", "'five'"),
        ("[daq]\nport = 70000\n", "[daq] port", "70000"),
        ("[daq]\ntimeout_s = -1.0\n", "[daq] timeout_s", "-1.0"),
        ("[daq]\nsetup_timeout_s = 0\n", "[daq] setup_timeout_s", "0.0"),
        ("[daq]\nsetup_timeout_s = 'long'\n", "[daq] setup_timeout_s", "'long'"),
        ("[daq]\nsetup_timeout_s = 600.0\n", "[daq] setup_timeout_s", "600.0"),
        ("[daq]\ndac_registers = [1000]\n", "[daq] dac_registers", "[1000]"),
        ("[sensors.p2]\nv_hi = 'high'\n", "[sensors.p2] v_hi", "'high'"),
        ("[sensors.force]\nain = 1\n", "[sensors.force] ain", "1"),
        ("[sensors.position]\nv_lo = 10.0\n", "[sensors.position] v_hi", "10.0"),
        ("[sensors.position]\nain = true\n", "[sensors.position] ain", "True"),
        ("[sensors.position]\nlo = nan\n", "[sensors.position] lo", "nan"),
        ("[sensors.temperature]\nain = 4\n", "[sensors.temperature]", "unknown sensor"),
        ("[supervisor]\noverrun_policy = 'panic'\n", "[supervisor] overrun_policy", "'panic'"),
        ("[supervisor]\nstuck_samples = 1\n", "[supervisor] stuck_samples", "1"),
        (
            "[supervisor]\nwatchdog_timeout = 0.1\n",
            "[supervisor] watchdog_timeout",
            "did you mean 'watchdog_timeout_s'?",
        ),
        ("[regulators]\nu2_dac = 0\n", "[regulators] u2_dac", "0"),
        ("[regulators]\nv_max = 9.0\n", "[regulators] v_min..v_max", "9.0"),
        ("[daq]\ndac_registers = [2, 1002]\n", "[daq] dac_registers", "[2, 1002]"),
        ("[loop]\nsample_time_s = 0\n", "[loop] sample_time_s", "0.0"),
        ("[rig]\nsupply_kpa = -7\n", "[rig] supply_kpa", "-7.0"),
    ],
)
def test_malformed_entry_names_field_and_value(tmp_path, text, field, value):
    p = tmp_path / "rig.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as exc:
        load_rig_config(p)
    msg = str(exc.value)
    assert field in msg and value in msg and str(p) in msg


def test_syntax_error_and_missing_file(tmp_path):
    p = tmp_path / "rig.toml"
    p.write_text("[daq\nport = 1\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_rig_config(p)
    with pytest.raises(OSError, match="cannot read rig config"):
        load_rig_config(tmp_path / "nope.toml")


def test_cli_reports_bad_config_in_one_line(tmp_path):
    p = tmp_path / "rig.toml"
    p.write_text("[sensors.p1]\nv_lo = 'one volt'\n")
    r = run_cli("run", "--config", str(p), "--fast", "--duration", "1", "--log", str(tmp_path / "r.csv"))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert "[sensors.p1] v_lo = 'one volt'" in lines[0]
    r = run_cli("rig-server", "--config", str(p), "--port", "0", "--duration", "1")
    assert r.returncode == 2 and "[sensors.p1] v_lo" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_docs_show_the_shipped_default():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "runtime.md").read_text(encoding="utf-8")
    assert default_config_text() in doc  # docs/runtime.md quotes the default verbatim


def test_undeliverable_balance_names_the_field(tmp_path):
    from pneutune.runtime import prepare_run

    p = tmp_path / "rig.toml"
    p.write_text("[rig]\nbalance_kpa = 900.0\n")
    with pytest.raises(ValueError, match=r"\[rig\] balance_kpa = 900"):
        prepare_run(controller="p", backend="sim", reference="step:1", duration_s=1.0, config=p)
