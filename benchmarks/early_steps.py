"""The first twelve seconds on the envelope (brief s38_d): per plant, the first step's and the later steps'
overshoot of a square from no knowledge; printed, nothing asserted.

Plants: the draws of branch i37a's acceptance check (`scratch/accept_21_22.py`, numpy seeds 777 then 4242, 30 each,
then further draws of the same generators) until `--per-cylinder` of each cylinder; each gets the CLI's path
(`cli_simulate.plant_from_options`, `make_controller("self-tuning", ...)`, `simulate_run`), a square of the drawn
amplitude (+-5 or +-10 mm) at 0.25 Hz from the twin's reset, 12 s.  Judged on the twin's true position: stop
contacts (within 0.05 mm of a stop), soft-limit passages (1 mm inside), each step's overshoot (% of the step).
"First" is the first step; "later" the worst of the steps after it.  Per plant it also records b2 (the estimate)
when the cautious start ends and 10 s later's b2 (the ratio says how far the law's gain was off when the caution
ended), for tracing a bad step by cause.

    python benchmarks/early_steps.py --per-cylinder 40 [--str '{"json": "settings"}'] [--out rows.json]
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

STOP_BAND_MM = 0.05
SOFT_MM = 1.0


def draw(rng: np.random.Generator, rng_seed: int, i: int) -> dict:
    """One draw, as `scratch/accept_21_22.py`'s `draw_plants` (the same order of the generator's calls)."""
    return dict(
        cyl=str(rng.choice(["airpel", "lip-seal"])),
        mass_kg=float(rng.uniform(1, 11)),
        supply_kpa=float(rng.uniform(400, 800)),
        conductance_scale=float(np.exp(rng.uniform(np.log(0.5), np.log(2.0)))),
        noise_scale=float(rng.uniform(0, 3)),
        sample_time=float(rng.uniform(0.020, 0.050)),
        amp=float(rng.choice([5.0, -5.0, 10.0, -10.0])),
        seed=int(400 + (rng_seed + i) % 40),
    )


def plants(per_cylinder: int) -> list[dict]:
    """The i37a draws (777: 30, 4242: 30), then more of 777's and 4242's streams in turn, until `per_cylinder`
    of each cylinder."""
    gens = {777: np.random.default_rng(777), 4242: np.random.default_rng(4242)}
    idx = {777: 0, 4242: 0}
    out: list[dict] = []
    counts = {"airpel": 0, "lip-seal": 0}

    def take(rs: int) -> None:
        d = draw(gens[rs], rs, idx[rs])
        d["draw"] = f"{rs}:{idx[rs]}"
        idx[rs] += 1
        if counts[d["cyl"]] < per_cylinder:
            counts[d["cyl"]] += 1
            out.append(d)

    for rs in (777, 4242):
        for _ in range(30):
            take(rs)
    turn = 0
    while min(counts.values()) < per_cylinder:
        take((777, 4242)[turn % 2])
        turn += 1
    return out


def draw_params(d: dict):
    """A draw's plant parameters, as the CLI's plant options build them (`cli_simulate.plant_from_options`)."""
    from pneutune.experiments.cli_simulate import plant_from_options

    params, _bal, _note = plant_from_options(
        d["cyl"],
        mass_kg=d["mass_kg"],
        supply_kpa=d["supply_kpa"],
        sample_time_s=d["sample_time"],
        conductance_scale=d["conductance_scale"],
        noise_scale=d["noise_scale"],
    )
    return params


def one(d: dict, str_kwargs: dict) -> dict:
    """One plant's square: contacts, per-step overshoot (%), the caution's end (s) and b2 there and at 12 s."""
    from pneutune.control import _kernels as K
    from pneutune.experiments.runs import make_controller, simulate_run
    from pneutune.reference import parse_reference

    params = draw_params(d)
    ctrl, p, vm = make_controller("self-tuning", d["cyl"], seed=d["seed"], params=params, **str_kwargs)
    log: list[tuple[float, float, float]] = []

    def on_sample(k: int, _rig: object) -> None:  # before sample k is read: the state after step k - 1
        log.append((k * p.sample_time, float(ctrl._hist[K.H_CAUTIOUS]), float(ctrl.estimate.b2)))

    tr = simulate_run(
        p, ctrl, vm, parse_reference(f"square:{d['amp']:g}@0.25"), 12.0, seed=d["seed"], on_sample=on_sample
    )
    t, r, y = (np.asarray(tr[k]) for k in ("time_s", "reference_mm", "true_position_mm"))
    ch = np.flatnonzero(np.diff(r) != 0) + 1
    edges = [*ch, len(r)]
    ovs = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        s = np.sign(r[a] - r[a - 1])
        ovs.append(max(0.0, float(np.max((y[a:b] - r[a]) * s))) / abs(r[a] - r[a - 1]) * 100.0)
    lg = np.asarray(log)
    off = np.flatnonzero(lg[:, 1] < 0.5)
    t_end = float(lg[off[0], 0]) if off.size else None
    b2_end = float(lg[off[0], 2]) if off.size else None
    return dict(
        d,
        contact=bool(((y <= STOP_BAND_MM) | (y >= p.stroke_mm - STOP_BAND_MM)).any()),
        soft=bool(((y < SOFT_MM) | (y > p.stroke_mm - SOFT_MM)).any()),
        steps_t=[float(t[a]) for a in edges[:-1]],
        ovs=ovs,
        first=ovs[0],
        later=max(ovs[1:]),
        t_caution_end=t_end,
        b2_end=b2_end,
        b2_12s=float(lg[-1, 2]),
    )


def summary(rows: list[dict], label: str) -> None:
    """Contacts, soft passages, first/later overshoot median/p90/max, per cylinder and together."""
    for cyl in ("airpel", "lip-seal", None):
        rr = [x for x in rows if cyl is None or x["cyl"] == cyl]
        f = np.array([x["first"] for x in rr])
        later = np.array([x["later"] for x in rr])
        print(
            f"{label} {cyl or 'both':8s} n={len(rr)} contacts {sum(x['contact'] for x in rr)} "
            f"soft {sum(x['soft'] for x in rr)} | first med {np.median(f):.1f} p90 {np.percentile(f, 90):.1f} "
            f"max {f.max():.1f} % | later med {np.median(later):.1f} p90 {np.percentile(later, 90):.1f} "
            f"max {later.max():.1f} %"
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-cylinder", type=int, default=40)
    ap.add_argument("--str", default="{}", help="self-tuning settings (JSON) on top of the default")
    ap.add_argument("--out", default=None, help="write the per-plant rows (JSON) here")
    ap.add_argument("--only", default=None, help="comma-separated plant indices (for tracing)")
    ap.add_argument("--label", default="EARLY")
    a = ap.parse_args(argv)
    try:
        kw = json.loads(a.str)
    except json.JSONDecodeError as exc:
        sys.exit(f"early_steps: --str is not JSON: {exc}")
    ps = plants(a.per_cylinder)
    sel = range(len(ps)) if a.only is None else [int(i) for i in a.only.split(",")]
    rows = []
    for i in sel:
        x = one(ps[i], kw)
        x["i"] = i
        rows.append(x)
        te = None if x["t_caution_end"] is None else round(x["t_caution_end"], 2)
        b2r = "" if x["b2_end"] is None else f" b2 end/12s {x['b2_end']:.4f}/{x['b2_12s']:.4f}"
        print(
            f"#{i} {x['cyl']} M={x['mass_kg']:.2f} Ps={x['supply_kpa']:.0f} Cx{x['conductance_scale']:.2f} "
            f"n{x['noise_scale']:.2f} Ts={x['sample_time'] * 1e3:.1f} amp {x['amp']:+g} c{int(x['contact'])}"
            f"s{int(x['soft'])} caution end {te}{b2r} ov {[round(float(o), 1) for o in x['ovs']]}",
            flush=True,
        )
    summary(rows, a.label)
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(rows, fh)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
