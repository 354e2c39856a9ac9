"""The C core on a microcontroller (issue 28): the firmware example of embedded/examples against the C twin
on the host, and the Cortex-M4F build under QEMU (`make -C embedded check-m4`) with the figures that
embedded/README.md states.

The host part needs only the C compiler `make embedded` uses. The target part needs Debian's
gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm: skipped without them on a workstation,
a failure in CI (.ci/run installs them and sets PNEUTUNE_REQUIRE_C=1), like the C core's own tests.
`make test` runs `check-m4` before pytest; its QEMU runs are file targets, so this test's second
`make check-m4` compares and prints without running QEMU again.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
from pathlib import Path

import pytest

from _c_core import require_tools
from pneutune.control import ValveMap
from pneutune.operating_point import p_eq_kpa
from pneutune.rig import AIRPEL

ROOT = Path(__file__).resolve().parents[2]
EMB = ROOT / "embedded"
TS = 0.0365  # the paper's sample time (s), FW_SAMPLE_TIME_S
FAULT_AT = 82  # twin_loop.c: the fault starts at sample 82 (3 s)
STUCK_SAMPLES = 25  # SupervisorConfig.stuck_samples, pt_supervisor_config_default
WATCHDOG_S = 0.25  # SupervisorConfig.watchdog_timeout_s
TARGET_HINT = "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm (.ci/run does)"


def _trace(text: str) -> dict[int, list[dict]]:
    rows: dict[int, list[dict]] = {0: [], 1: [], 2: []}
    for line in text.splitlines():
        if line.startswith("S "):
            s, k, r, y, u, d0, d1, safe, trip = line.split()[1:]
            rows[int(s)].append(
                dict(k=int(k), r=float(r), y=float(y), u=float(u), dac=(int(d0), int(d1)), safe=int(safe), trip=trip)
            )
    return rows


@pytest.fixture(scope="module")
def host_run() -> tuple[str, dict[int, list[dict]]]:
    """examples/twin_loop.c built for the host (float core, double twin) and run: its output and trace."""
    require_tools(("make", "cc"), "a C compiler and make, as `make embedded` needs")
    subprocess.run(
        ["make", "-C", str(EMB), "--no-print-directory", "example-host"], check=True, capture_output=True, timeout=300
    )
    out = subprocess.run(
        [str(EMB / "build" / "twin_loop_host")], check=True, capture_output=True, text=True, timeout=120
    ).stdout
    return out, _trace(out)


def test_example_copies_the_airpel_preset(host_run):
    """The example's twin and its operating point are pneutune.rig.AIRPEL's: Peq (operating_point.p_eq_kpa) and
    the balance M g / A1 agree with Python."""
    out, _ = host_run
    m = re.search(r"# scenario 0: Peq (\S+) kPa, balance (\S+) kPa", out)
    assert m is not None, out[:200]
    bal = AIRPEL.nominal_balance_kpa
    assert float(m.group(2)) == pytest.approx(bal, abs=1e-3)
    assert float(m.group(1)) == pytest.approx(p_eq_kpa(bal, AIRPEL.supply_kpa), abs=1e-3)


def test_example_tracks_the_steps_on_the_twin(host_run):
    """The nominal run: no trip, the tick never falls back to the safe state, and a second before each next
    step the position is within 0.1 mm (about 20 LVDT counts) of every reference step (19 -> 25 -> 13 -> 19 mm)."""
    _, rows = host_run
    nominal = rows[0]
    assert len(nominal) == 274
    assert {r["trip"] for r in nominal} == {"ok"}
    assert not any(r["safe"] for r in nominal)
    for start, end in ((1.0, 4.0), (4.0, 7.0), (7.0, 10.0)):
        last_second = [r for r in nominal if end - 1.0 <= r["k"] * TS < end]
        worst = max(abs(r["y"] - r["r"]) for r in last_second)
        assert worst < 0.1, (start, end, worst)


def test_example_is_clean_under_sanitizers(host_run):
    """The same run built with -fsanitize=address,undefined (no recovery): exit 0, the same trace to the digit."""
    out, _ = host_run
    asan = subprocess.run(
        [str(EMB / "build" / "twin_loop_asan")],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=1"},
    )
    assert asan.returncode == 0, asan.stderr[-2000:]
    assert asan.stdout == out


def test_example_dac_counts_are_the_valve_map(host_run):
    """Every command written is eqs. (1)-(2) of pneutune.control.ValveMap in 12-bit counts over 0-5 V (one count
    of float rounding allowed)."""
    out, rows = host_run
    peq = float(re.search(r"Peq (\S+) kPa", out).group(1))
    vm = ValveMap(p_eq_kpa=peq, supply_kpa=AIRPEL.supply_kpa)
    for r in rows[0]:
        v1, v2 = vm.volts(r["u"])
        want = (round(v1 * 4095 / 5.0), round(v2 * 4095 / 5.0))
        assert abs(r["dac"][0] - want[0]) <= 1 and abs(r["dac"][1] - want[1]) <= 1, (r, want)


def test_example_safe_state_on_a_silent_adc(host_run):
    """Scenario 1, the ADC silent from sample 82: every sample from then on drives the safe state (no position),
    the watchdog trips at the first sample more than 0.25 s after the last good read, and the DAC holds the
    valve map of the safe balance throughout."""
    _, rows = host_run
    run = rows[1]
    assert not any(r["safe"] for r in run[:FAULT_AT])
    after = run[FAULT_AT:]
    assert all(r["safe"] and math.isnan(r["y"]) for r in after)
    first_trip = next(r["k"] for r in run if r["trip"] != "ok")
    expected = next(k for k in range(FAULT_AT, len(run)) if (k - (FAULT_AT - 1)) * TS > WATCHDOG_S)
    assert first_trip == expected and run[first_trip]["trip"] == "watchdog"
    assert len({r["dac"] for r in after}) == 1


def test_example_safe_state_on_a_stuck_position(host_run):
    """Scenario 2, the position channel frozen from sample 82: sensor-stuck latches at the 25th identical
    reading (counted from the first of them: a load at rest may read the frozen counts a sample or two before the
    freeze), the safe state from then on."""
    _, rows = host_run
    run = rows[2]
    first_same = FAULT_AT
    while first_same > 0 and run[first_same - 1]["y"] == run[FAULT_AT]["y"]:
        first_same -= 1
    assert FAULT_AT - first_same < STUCK_SAMPLES  # the freeze itself, not a load at rest, trips
    first_trip = next(r["k"] for r in run if r["trip"] != "ok")
    assert first_trip == first_same + STUCK_SAMPLES - 1
    assert run[first_trip]["trip"] == "sensor-stuck"
    assert all(r["safe"] for r in run[first_trip:]) and not any(r["safe"] for r in run[:first_trip])


def _readme_figure(label: str) -> float:
    """A number of embedded/README.md's Cortex-M4F table: the -O2 column of the row starting with `label`."""
    text = (EMB / "README.md").read_text(encoding="utf-8")
    m = re.search(r"^\| " + re.escape(label) + r" \|\s*([\d ,.]+?)\s*(?:B|instructions)?\s*\|", text, re.MULTILINE)
    assert m is not None, f"embedded/README.md has no row {label!r}"
    return float(m.group(1).replace(",", "").replace(" ", ""))


def test_target_m4_under_qemu():
    """`make -C embedded check-m4`: the vectors pass on the Cortex-M4F model within the float tolerance over the
    same comparisons as the host float build, the firmware example's trace on the target matches the host's,
    and the figures embedded/README.md states are within 10 % of the ones measured now (they go stale
    when the core changes: re-measure with `make -C embedded check-m4`)."""
    require_tools(("make", "arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm"), TARGET_HINT)
    # the Makefile bounds each of its 4 QEMU runs by QEMU_TIMEOUT_S (900 s; the environment's, as make reads it):
    # this bound only catches a make that hangs elsewhere, so it follows that one, with the builds' time on top
    qemu_s = float(os.environ.get("QEMU_TIMEOUT_S", "900"))
    res = subprocess.run(
        ["make", "-C", str(EMB), "--no-print-directory", "check-m4"],
        capture_output=True,
        text=True,
        timeout=4 * qemu_s + 600,
    )
    out = res.stdout + res.stderr
    assert res.returncode == 0, out[-3000:]
    assert "compare_m4: every vector file within the float tolerance on the target and on the host" in out
    assert "trips and safe states at the same samples" in out
    # the vector reader on 3 x str_steps.csv on the target: every row, one case at a time, memory of one case
    steps = (EMB / "tests" / "vectors" / "str_steps.csv").read_text(encoding="utf-8").splitlines()
    rows_1x = sum(1 for line in steps if line and not line.startswith("#")) - 1  # less the header
    reader = r"^test_vectors: str_steps.csv: (\d+) rows, \d+ cases \((\d+) copies\).* at most (\d+) rows"
    m = re.search(reader, out, re.MULTILINE)
    assert m is not None and "test_vectors: ok" in out, out[-3000:]
    assert int(m[2]) >= 3 and int(m[1]) == int(m[2]) * rows_1x
    assert int(m[3]) <= 512  # the longest case is 200 rows: not the file's 12 000
    # arm-none-eabi-size: text data bss dec hex filename
    size_rows = re.findall(r"^\s*(\d+)\s+(\d+)\s+(\d+)\s+\d+\s+[0-9a-f]+\s+(\S+)$", out, re.MULTILINE)
    flash = {Path(f).name: int(text) + int(data) for text, data, _, f in size_rows}  # .data's image is in flash
    ram = {Path(f).name: int(data) + int(bss) for _, data, bss, f in size_rows}
    stack = int(re.search(r"^\s+pt_str_step_f32\s+(\d+) B", out, re.MULTILINE).group(1))
    painted = int(re.search(r"^default .*stack <= (\d+) B \(painted\)", out, re.MULTILINE).group(1))
    insns = {
        m[0]: float(m[1]) for m in re.findall(r"^(default|paper)\s+pt_str_step: (\d+) instructions", out, re.MULTILINE)
    }
    measured = {
        "`pneutune.o` flash": flash["pneutune.o"],
        "`fw_tick.o` flash": flash["fw_tick.o"],
        "firmware image flash": flash["fw_image.elf"],
        "firmware image RAM": ram["fw_image.elf"],
        "`pt_str_step` stack": stack,
        "`pt_str_step` instructions, default": insns["default"],
        "`pt_str_step` instructions, paper": insns["paper"],
    }
    assert painted <= stack + 64, (painted, stack)  # the paint sees newlib's leaf calls too: close to the static
    for label, value in measured.items():
        stated = _readme_figure(label)
        assert abs(stated - value) <= 0.1 * value, f"README {label}: {stated}, measured {value}"
