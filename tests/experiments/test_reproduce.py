"""`pneutune reproduce --quick`: the paper's claims checked with the experiments' own numbers.

One quick reproduction through the real CLI (module-scoped), then each acceptance claim
of the issue is read back from its metrics.json.
"""

import json
import shutil
import subprocess
import sys

import pytest

#: The metrics.json schema of issue 4: every group with at least these numeric keys.
SCHEMA = {
    "identified": {"a1", "b2", "balance_kpa", "balance_true_kpa", "sample_time_s"},
    "fig05": {"overshoot_pct", "rise_time_s", "steady_state_error_mm"},
    "fig07": {"overshoot_pct", "rise_time_s", "steady_state_error_mm"},
    "fig09": {"overshoot_up_pct", "overshoot_down_pct", "steady_error_mm", "stop_contact_after_2s", "refused_after_5s"},
    "fig09_default": {
        "overshoot_up_pct",
        "overshoot_down_pct",
        "steady_error_mm",
        "stop_contact_after_2s",
        "refused_after_5s",
    },
    "fig10_12": {"a1_final", "b2_final", "balance_final_kpa", "balance_true_kpa", "converged_after_s"},
    "fig13_14": {"rms_error_mm_lip_seal", "rms_error_mm_airpel"},
    "fig15_16": {"peak_friction_n_lip_seal", "peak_friction_n_airpel"},
    "session_change": {
        "rms_error_mm_fixed",
        "rms_error_mm_fixed_new_balance",
        "rms_error_mm_self_tuning",
        "balance_reconverged_after_s",
    },
    "envelope": {"runs", "hard_failures", "hard_failure_rate", "spec_failures", "spec_failure_rate", "infeasible"},
    "envelope_delay_told": {"runs", "hard_failures", "hard_failure_rate", "spec_failures", "spec_failure_rate"},
}

FIGURES = ["fig05", "fig07", "fig09", "fig10", "fig11", "fig12", "fig13", "fig14", "fig15", "fig16"]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    r = subprocess.run(
        [sys.executable, "-m", "pneutune.cli", "reproduce", "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stderr
    return out, json.loads((out / "metrics.json").read_text())


def test_every_output_is_written(report):
    out, metrics = report
    for f in FIGURES:
        assert (out / f"{f}.png").stat().st_size > 1000, f
    assert (out / "index.html").stat().st_size > 10000
    assert len(list((out / "traces").glob("*.csv"))) >= 8
    for group, keys in SCHEMA.items():
        assert keys <= set(metrics[group]), (group, keys - set(metrics[group]))
        for k in keys:
            assert isinstance(metrics[group][k], (int, float)), (group, k, metrics[group][k])


def test_identified_model_matches_the_paper(report):
    ident = report[1]["identified"]
    assert -0.80 <= ident["a1"] <= -0.70
    assert 0.047 <= ident["b2"] <= 0.071
    assert abs(ident["balance_kpa"] - ident["balance_true_kpa"]) <= 0.05 * ident["balance_true_kpa"]
    # identified at the twin's own sample interval, and b2 where b2 ∝ Ts² puts it: docs/rig.md's
    # calibration grid gives b2 / Ts² = 43.8-44.3 mm/kPa/s² from 30 to 40 ms
    from pneutune.rig import AIRPEL

    assert ident["sample_time_s"] == AIRPEL.sample_time
    assert ident["b2"] / ident["sample_time_s"] ** 2 == pytest.approx(44.0, rel=0.03)


def test_pole_placement_beats_p_control(report):
    m = report[1]
    assert m["fig05"]["overshoot_pct"] > 30.0
    assert m["fig07"]["overshoot_pct"] < m["fig05"]["overshoot_pct"]
    assert m["fig07"]["rise_time_s"] < m["fig05"]["rise_time_s"]
    assert m["fig05"]["step_direction"] == m["fig07"]["step_direction"] == "up"


def test_self_tuning_converges(report):
    f = report[1]["fig10_12"]
    assert abs(f["balance_final_kpa"] - f["balance_true_kpa"]) <= 0.05 * f["balance_true_kpa"]
    assert f["converged_after_s"] is not None and f["converged_after_s"] <= 10.0
    # the recursive estimate ends where batch least squares on the same closed-loop data puts the model
    # (measured: b2 within 2.3 %, a1 within 0.03), far from where it started
    assert f["b2_final"] == pytest.approx(f["b2_batch_on_own_data"], rel=0.10)
    assert f["a1_final"] == pytest.approx(f["a1_batch_on_own_data"], abs=0.05)
    assert abs(f["a1_final"] - f["a1_initial"]) > 0.3 and abs(f["b2_final"] - f["b2_initial"]) > 0.005


def test_friction_claims(report):
    m = report[1]
    assert m["fig13_14"]["rms_error_mm_lip_seal"] >= 3.0 * m["fig13_14"]["rms_error_mm_airpel"]
    assert m["fig15_16"]["peak_friction_n_lip_seal"] >= 10.0 * m["fig15_16"]["peak_friction_n_airpel"]


def test_session_change_favours_self_tuning(report):
    s = report[1]["session_change"]
    assert s["rms_error_mm_self_tuning"] < s["rms_error_mm_fixed"]
    # the balance estimate does re-converge, within the phase before the supply change
    phase = s["supply_change_at_s"] - s["load_change_at_s"]
    assert s["balance_reconverged_after_s"] is not None and 0 < s["balance_reconverged_after_s"] < phase
    # and the fixed design told the new balance is the best a fixed design can do: better than the old one
    assert s["rms_error_mm_fixed_new_balance"] < s["rms_error_mm_fixed"]


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.mark.browser
@pytest.mark.skipif(_chromium() is None, reason="headless Chromium not installed (.ci/run installs it)")
def test_every_image_loads_in_a_browser(report, tmp_path):
    out, _ = report
    page = (out / "index.html").read_text()
    probe = (
        "<script>window.addEventListener('load',()=>{const w=[...document.images].map(i=>i.naturalWidth);"
        "document.body.setAttribute('data-widths',w.join(','));});</script></body>"
    )
    test_page = out / "probe.html"
    test_page.write_text(page.replace("</body>", probe))
    r = subprocess.run(
        [
            _chromium(),
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={tmp_path / 'profile'}",
            "--virtual-time-budget=10000",
            "--dump-dom",
            test_page.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    marker = r.stdout.split('data-widths="', 1)
    assert len(marker) == 2, "the page's load handler did not run"
    widths = [int(w) for w in marker[1].split('"', 1)[0].split(",") if w]
    assert len(widths) >= len(FIGURES)
    assert all(w > 0 for w in widths), widths


def test_the_page_reads_as_a_reviewer_reads_it(report):
    """No cell reading None / False / nan, no name from the code, the run's provenance once."""
    from pneutune.report.html import reader_problems

    out, _ = report
    page = (out / "index.html").read_text()
    assert reader_problems(page) == {}
    assert page.count("noise seed 0") == 1
    assert page.count("<table class='matrix'>") >= 5  # Figs. 9-12, session change, design margin, controllers, envelope


@pytest.mark.browser
@pytest.mark.skipif(_chromium() is None, reason="headless Chromium not installed (.ci/run installs it)")
def test_the_report_prints_to_a_pdf_and_its_controllers_section_is_short(report, tmp_path):
    """The print stylesheet through headless Chromium: a PDF of A4 pages with every figure in it (the 200 dpi
    copies); on a 1400 px screen the controllers section is under 3 screens (1400 x 900)."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright not installed (the test extra)")
    import re

    from pneutune.report.pdf import write_pdf

    out, _ = report
    pdf = write_pdf(out / "index.html", tmp_path / "report.pdf", chromium=_chromium())
    data = pdf.read_bytes()
    assert data.startswith(b"%PDF-")
    pages = len(re.findall(rb"/Type\s*/Page[^s]", data))
    assert 9 <= pages <= 60, pages  # every section from a new page, none split into slivers
    assert len(re.findall(rb"/Subtype\s*/Image", data)) >= len(FIGURES)
    assert b"/MediaBox [0 0 594.9" in data or b"/MediaBox [0 0 595" in data  # A4 (595 x 842 pt)
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=_chromium(), args=["--no-sandbox", "--disable-gpu"])
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.goto((out / "index.html").as_uri())
            height = page.evaluate(
                "() => document.getElementById('envelope').getBoundingClientRect().top"
                " - document.getElementById('controllers').getBoundingClientRect().top"
            )
        finally:
            browser.close()
    assert 0 < height < 3 * 900, height


def test_default_self_tuner_shows_a_user_no_overshoot_contact_or_refusal(report):
    """Issue 9's nominal acceptance on Fig. 9's run: worst overshoot <= 10 % both ways, no stop
    contact after 2 s, no refused redesign after 5 s — and a lower RMS error than the paper's algorithm."""
    d, p = report[1]["fig09_default"], report[1]["fig09"]
    assert max(d["overshoot_up_pct"], d["overshoot_down_pct"]) <= 10.0
    assert not d["stop_contact_after_2s"] and d["refused_after_5s"] == 0
    assert d["steady_error_mm"] <= 0.05
    assert d["rms_error_mm"] < p["rms_error_mm"]


def test_envelope_study_runs_the_sweep_and_finds_no_hard_failure(report):
    """The quick envelope sample (16 plants, both cylinders): every plant judged, none fails hard without
    delay; the told-delay study ran on the same plants."""
    out, m = report
    e, d = m["envelope"], m["envelope_delay_told"]
    assert e["runs"] + e["infeasible"] == 16 and e["runs"] >= 12
    assert e["hard_failures"] == 0
    assert d["runs"] == e["runs"] and d["hard_failure_rate"] <= 0.05
    assert (out / "envelope.png").stat().st_size > 1000
