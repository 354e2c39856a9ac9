"""Figs. 15-16 of the paper: friction against velocity, lip seal and Airpel (Section IV).

As the paper does: "the frictional forces within the cylinder were calculated by
examining the forces due to the pressures P1 and P2, and then subtracting the force
applied externally by the cylinder (measured by the force sensor)".  With the piston and
rod's own weight and inertia (Newton's second law on the piston):

    F_friction = P1 A1 - P2 A2 - F_rod - m_piston (g + a)

from the sensor readings of the sine runs of Figs. 13-14; velocity and acceleration by
differencing the LVDT position.  The Airpel's true friction is far below the force
transducer's accuracy (+-0.5 % of 890 N = +-4.45 N), so both estimates are low-pass
filtered (zero-phase) before the peaks are compared, and the figure says so.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.signal import butter, filtfilt

from pneutune.devices import FORCE, GRAVITY_M_S2
from pneutune.experiments.base import Context, ExperimentResult
from pneutune.experiments.fig13_14 import SETTLE_S, SINE, sine_runs
from pneutune.report.plots import Panel, Series, save_figure
from pneutune.report.tables import fmt, fmt_unit

CLAIM = (
    "The conventional cylinder shows large friction and stick-slip at low speed, the Airpel a much smaller "
    "friction (acceptance: lip-seal / Airpel peak filtered friction estimate ≥ 10)."
)

#: Cut-off (Hz) of the zero-phase 2nd-order Butterworth filter applied to the estimates.
FILTER_HZ = 1.0


def lowpass(x, sample_time: float, cutoff_hz: float = FILTER_HZ) -> np.ndarray:
    """Zero-phase 2nd-order Butterworth low-pass (scipy.signal.filtfilt), offline."""
    b, a = butter(2, cutoff_hz, fs=1.0 / sample_time)
    return filtfilt(b, a, np.asarray(x, dtype=float))


def friction_estimate(trace, params) -> dict[str, np.ndarray]:
    """Friction (N) and velocity (mm/s) from the sensors, raw and filtered, as the paper computes it."""
    ts = params.sample_time
    a1_mm2, a2_mm2 = params.area_cap_mm2, params.area_rod_mm2
    y = np.asarray(trace["position_mm"])
    v = np.gradient(y, ts)  # mm/s
    acc = np.gradient(lowpass(v, ts), ts) * 1e-3  # m/s^2
    pneumatic = (trace["p1_kpa"] * a1_mm2 - trace["p2_kpa"] * a2_mm2) * 1e-3  # kPa*mm^2 = 1e-3 N
    raw = pneumatic - trace["force_n"] - params.piston_mass_kg * (GRAVITY_M_S2 + acc)
    return {
        "velocity_mm_s": lowpass(v, ts),
        "friction_raw_n": raw,
        "friction_n": lowpass(raw, ts),
        "true_velocity_mm_s": trace["true_velocity_mm_s"],
        "true_friction_n": trace["true_friction_n"],
    }


def run(ctx: Context) -> ExperimentResult:
    """Run Figs. 15-16 from the sine runs of Figs. 13-14."""
    runs = sine_runs(ctx)
    est, peak, true_peak = {}, {}, {}
    for name, r in runs.items():
        e = friction_estimate(r["trace"], r["params"])
        keep = r["trace"]["time_s"] >= SETTLE_S
        est[name] = {k: v[keep] for k, v in e.items()}
        peak[name] = float(np.max(np.abs(est[name]["friction_n"])))
        true_peak[name] = float(np.max(np.abs(est[name]["true_friction_n"])))
    ratio = peak["lip-seal"] / peak["airpel"]
    vspan = {
        n: (float(np.max(np.abs(e["velocity_mm_s"]))), float(np.max(np.abs(e["true_velocity_mm_s"]))))
        for n, e in est.items()
    }
    sine_v = 2 * np.pi * SINE.frequency_hz * SINE.amplitude_mm
    why_v = (
        "The estimate's velocity is the LVDT position differenced and low-pass filtered at "
        f"{FILTER_HZ:g} Hz, so it spans the sine's own ±{sine_v:.1f} mm/s (2π·{SINE.frequency_hz:g} Hz·"
        f"{SINE.amplitude_mm:g} mm); the twin's true velocity (black) also holds the short slips of "
    )
    captions = {
        "fig15": (
            f"Lip-seal cylinder: friction against velocity on the {SINE.amplitude_mm:g} mm, {SINE.frequency_hz:g} Hz "
            "sine of Fig. 13. Grey dots: the raw estimate P1·A1 − P2·A2 − rod force − piston weight and "
            f"inertia; blue: filtered at {FILTER_HZ:g} Hz; black: the twin's true friction against its true "
            f"velocity. {why_v}stick-slip, up to ±{vspan['lip-seal'][1]:.0f} mm/s, which the filter smooths "
            f"away (estimate within ±{vspan['lip-seal'][0]:.1f} mm/s). The seal's friction jumps at zero "
            "velocity: stick-slip."
        ),
        "fig16": (
            f"Airpel cylinder, same sine (Fig. 14): the same estimate, filtered at {FILTER_HZ:g} Hz because the "
            f"Airpel's true friction (black, peak {true_peak['airpel']:.3f} N) is far below the force "
            f"transducer's accuracy (±{FORCE.accuracy:.2f} N): the raw estimate (grey) is sensor noise. "
            f"Velocities: estimate within ±{vspan['airpel'][0]:.1f} mm/s, true within "
            f"±{vspan['airpel'][1]:.1f} mm/s."
        ),
    }
    metrics = {
        "peak_friction_n_lip_seal": peak["lip-seal"],
        "peak_friction_n_airpel": peak["airpel"],
        "peak_friction_ratio": ratio,
        "true_peak_friction_n_lip_seal": true_peak["lip-seal"],
        "true_peak_friction_n_airpel": true_peak["airpel"],
        "filter_cutoff_hz": FILTER_HZ,
        "force_transducer_accuracy_n": FORCE.accuracy,
    }
    return ExperimentResult(
        key="fig15_16",
        title="Figs. 15–16 — Friction against velocity: lip seal and Airpel",
        caption=(
            "Friction estimated as the paper does, P1·A1 − P2·A2 − measured rod force − piston weight and "
            f"inertia, from the sensors of the sine runs of Figs. 13–14, low-pass filtered at {FILTER_HZ:g} Hz "
            "(zero-phase Butterworth): the Airpel's true friction is far below the force transducer's "
            f"accuracy (±{FORCE.accuracy:.2f} N), so its unfiltered estimate is sensor noise. Grey: raw "
            "estimate; black: the twin's true friction against its true velocity."
        ),
        claim=CLAIM,
        metrics={"fig15_16": metrics},
        holds=bool(ratio >= 10.0),
        verdict=(
            f"The filtered friction estimate peaks at {fmt_unit(peak['lip-seal'], 'N')} on the lip seal and "
            f"{fmt_unit(peak['airpel'], 'N')} on the Airpel, {fmt(ratio)} times smaller. The twin's true peaks are "
            f"{fmt_unit(true_peak['lip-seal'], 'N')} and {fmt_unit(true_peak['airpel'], 'N')}: the Airpel's estimate "
            "is the force transducer's noise."
        ),
        traces={f"{n.replace('-', '_')}_friction": v for n, v in est.items()},
        plot=_plot,
        captions=captions,
    )


def _plot(r: ExperimentResult, out: Path) -> list[Path]:
    paths = []
    for key, fig, label in (
        ("lip_seal_friction", "fig15", "Conventional (lip-seal) cylinder"),
        ("airpel_friction", "fig16", "Airpel"),
    ):
        e = r.traces[key]
        paths.append(
            save_figure(
                out / f"{fig}.png",
                f"Fig. {fig[3:]} — {label} friction characteristics",
                [
                    Panel(
                        [
                            Series(
                                e["velocity_mm_s"],
                                e["friction_raw_n"],
                                "estimate, raw",
                                ".",
                                {"color": "0.75", "ms": 2},
                            ),
                            Series(e["velocity_mm_s"], e["friction_n"], f"estimate, filtered {FILTER_HZ:g} Hz", "-"),
                            Series(
                                e["true_velocity_mm_s"], e["true_friction_n"], "true friction (twin)", "k.", {"ms": 2}
                            ),
                        ],
                        "friction (N)",
                        xlabel="velocity (mm/s)",
                    ),
                ],
            )
        )
    return paths
