"""`--controller-args` of `pneutune simulate` (and `run`: tests/runtime/test_runtime_modbus.py over the lockstep twin):
the controller's keyword arguments from the command line, the Python call's run; a refusal is one line."""

import numpy as np
import pytest

from pneutune import cli
from pneutune.controller_args import merge_args, parse_controller_args

#: The lip seal, one 5 mm step, 4 s: long enough for the fine positioning to act (its trace differs from 2 s on).
SIM = ["simulate", "--cylinder", "lip-seal", "--reference", "step:5", "--duration", "4"]
OFF = '{"fine_positioning": false}'


def _csv(path):
    data = np.genfromtxt(path, delimiter=",", names=True)
    return {k: data[k] for k in data.dtype.names}


def test_an_argument_changes_the_run_as_the_python_call_does(tmp_path, capsys):
    """`{"fine_positioning": false}` on the lip seal: another trace than the default's, and the trace of
    `make_controller(..., fine_positioning=False)` run by `simulate_run`, to the CSV's 17 digits."""
    from pneutune.experiments.runs import make_controller, simulate_run
    from pneutune.reference import parse_reference

    assert cli.main([*SIM, "--out", str(tmp_path / "default.csv")]) == 0
    assert cli.main([*SIM, "--out", str(tmp_path / "off.csv"), "--controller-args", OFF]) == 0
    capsys.readouterr()
    default, off = _csv(tmp_path / "default.csv"), _csv(tmp_path / "off.csv")
    assert not np.array_equal(default["position_mm"], off["position_mm"])
    ctrl, params, vm = make_controller("self-tuning", "lip-seal", fine_positioning=False)
    assert ctrl.config.fine_positioning is False
    trace = simulate_run(params, ctrl, vm, parse_reference("step:5"), 4.0)
    for c in ("position_mm", "u_prime_kpa", "balance_kpa"):
        assert np.array_equal(off[c], trace[c], equal_nan=True), c


def test_an_at_file_toml_is_the_inline_json(tmp_path, capsys):
    """`@args.toml` (a table, fine_settings nested) gives the run the same JSON inline gives."""
    toml = tmp_path / "args.toml"
    toml.write_text("fine_positioning = false\n\n[fine_settings]\npulse_samples = 3\n", encoding="utf-8")
    inline = '{"fine_positioning": false, "fine_settings": {"pulse_samples": 3}}'
    assert parse_controller_args(f"@{toml}") == parse_controller_args(inline)
    assert cli.main([*SIM, "--out", str(tmp_path / "toml.csv"), "--controller-args", f"@{toml}"]) == 0
    assert cli.main([*SIM, "--out", str(tmp_path / "json.csv"), "--controller-args", inline]) == 0
    capsys.readouterr()
    assert (tmp_path / "toml.csv").read_bytes() == (tmp_path / "json.csv").read_bytes()


@pytest.mark.parametrize(
    ("args", "words"),
    [
        ('{"fine_positioningg": false}', "--controller-args: fine_positioningg = false: not an argument of "
         "--controller self-tuning (did you mean 'fine_positioning'?)"),
        ('{"fine_positioning": "yes"}', "--controller-args: fine_positioning must be True or False, got 'yes'"),
        ('{"fine_settings": {"pulse_samplez": 3}}', "--controller-args: fine_settings has no field 'pulse_samplez' "
         "(--controller self-tuning; given fine_settings = {'pulse_samplez': 3})"),
        ('{"fine_positioning": false', "--controller-args: not valid JSON"),
        ('[1, 2]', "--controller-args: the JSON is [1, 2]: expected a table"),
        ('{"fine_settings": {"pulse_samples": NaN}}', "--controller-args: fine_settings.pulse_samples = nan: "
         "expected a finite number"),
        ('{"seal_rate": null}', "--controller-args: seal_rate = None: expected a number, string, boolean"),
        ("@nowhere.yaml", "--controller-args: @nowhere.yaml: expected a .json or .toml file"),
        ("@nowhere.toml", "cannot read --controller-args @nowhere.toml"),
    ],
)  # fmt: skip
def test_a_refused_argument_is_one_line(args, words, tmp_path, capsys):
    """Unknown key, bad value, bad JSON, not a table, not plain data, a file: one line naming it, exit 2."""
    out = tmp_path / "never.csv"
    assert cli.main([*SIM, "--out", str(out), "--controller-args", args]) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert words in lines[0], lines[0]
    assert not out.exists()


def test_bad_toml_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("fine_positioning = \n", encoding="utf-8")
    assert cli.main([*SIM, "--out", str(tmp_path / "x.csv"), "--controller-args", f"@{bad}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"pneutune: --controller-args: @{bad}: not valid TOML") and "\n" not in err, err


def test_run_merges_the_args_over_the_session_the_users_winning():
    """`pneutune run`'s builder: the user's arguments over what it chose (a table merged key by key), the
    description naming them; an unknown one refused in one line."""
    from pneutune.control import ValveMap
    from pneutune.rig import preset
    from pneutune.runtime.run_controller import build_controller

    assert merge_args({"a": 1, "fine_settings": {"x": 1, "y": 2}}, {"a": 2, "fine_settings": {"y": 3}}) == {
        "a": 2,
        "fine_settings": {"x": 1, "y": 3},
    }
    params = preset("lip-seal")
    vm = ValveMap.for_rig(params)
    ctrl, desc = build_controller(
        "self-tuning", vm, 200.0, params.sample_time, params=params, args={"fine_positioning": False}
    )
    assert ctrl.config.fine_positioning is False and desc.endswith('--controller-args {"fine_positioning": false}')
    base, _ = build_controller("self-tuning", vm, 200.0, params.sample_time, params=params)
    assert base.config.fine_positioning is True
    # over what the command chose itself (P's kp from --kp, its balance from the configuration): the user's wins
    p, _ = build_controller("p", vm, 200.0, params.sample_time, kp=2.5, params=params, args={"kp": 4.0})
    assert p.kp == 4.0 and p.balance_kpa == 200.0
    with pytest.raises(ValueError, match=r"^--controller-args: kp_typo = 1: not an argument of --controller p$"):
        build_controller("p", vm, 200.0, params.sample_time, params=params, args={"kp_typo": 1})
