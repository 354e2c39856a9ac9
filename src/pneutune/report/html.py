"""The reproduction's outputs: one self-contained index.html, metrics.json and a CSV per trace."""

from __future__ import annotations

import base64
import html
import json
import re
from pathlib import Path

import numpy as np

from pneutune import __version__
from pneutune._json import json_safe
from pneutune.report.paper import FIGURE_CAPTIONS, PAPER_ROWS, metric_label
from pneutune.report.plots import PRINT_DPI
from pneutune.report.tables import MISSING, SIG, fmt, matrix_html

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,sans-serif;max-width:1000px;margin:2em auto;padding:0 1em;color:#222}
h1{margin-bottom:.2em} h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.5em 0} td,th{border:1px solid #ccc;padding:.25em .6em;text-align:left}
th{background:#f4f4f4} .ok{color:#0a7a2f;font-weight:600} .no{color:#b00020;font-weight:600}
.na{color:#666} figure{margin:1em 0} img{max-width:100%;border:1px solid #eee}
figcaption{font-size:.92em;color:#444} .claim{background:#f7f7fb;border-left:4px solid #88a;padding:.4em .8em}
code{background:#f2f2f2;padding:0 .2em} table.paper th{background:#eef3f8}
table.matrix{font-size:.92em} table.matrix caption{text-align:left;font-weight:600;padding:.2em 0}
table.matrix td{text-align:right;font-variant-numeric:tabular-nums} table.matrix td.best{font-weight:700}
table.matrix thead th{vertical-align:bottom} table.matrix tbody th{font-weight:400;background:#fafafa}
.tnote{font-size:.82em;color:#555;margin:-.2em 0 1em}
details{margin:.4em 0} summary{cursor:pointer;color:#335}
"""

#: The print stylesheet: A4 pages a reviewer reads on paper — no link chrome, figures and tables kept whole,
#: each study from a new page, the 200 dpi copies in place of the screen PNGs (`pneutune.report.pdf`).
_PRINT_CSS = """
@page{size:A4;margin:14mm 12mm}
@media print{
 body{max-width:none;margin:0;padding:0;font-size:10pt;color:#000}
 h2{break-before:page;margin-top:0} h2.first{break-before:auto}
 figure,table,.claim,.tnote{break-inside:avoid} figcaption a,.screen{display:none}
 a{color:#000;text-decoration:none} img{border:none;max-height:190mm;object-fit:contain}
 table.matrix{font-size:8.5pt} td,th{padding:.15em .4em} summary{display:none}
}
"""

DEFINITIONS = (
    "Overshoot: peak excursion past the new reference, in % of the travel from the position at the step. "
    "Rise time: 10 % to 90 % of that travel, each crossing interpolated between samples. "
    "Steady-state error: |mean position over the last quarter of the "
    "step's window − reference|. RMS error: root mean square of reference − measured position. "
    "Up = lifting the load (filling the cap-side chamber); down = lowering it. Positions in mm from the bottom "
    "of the stroke, pressures in kPa gauge, forces in N, time in s."
)


def _badge(holds: bool | None) -> str:
    if holds is None:
        return '<span class="na">no claim to test</span>'
    return '<span class="ok">holds</span>' if holds else '<span class="no">does not hold</span>'


def _fmt(v) -> str:
    return html.escape(fmt(v))


def write_traces(results: list, out: Path) -> list[Path]:
    """Write each trace as traces/<experiment>_<name>.csv; return the paths."""
    d = out / "traces"
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for r in results:
        for name, cols in r.traces.items():
            keys = list(cols)
            n = max(len(np.atleast_1d(cols[k])) for k in keys)
            arr = np.full((n, len(keys)), np.nan)  # a shorter column ends in NaN
            for j, k in enumerate(keys):
                col = np.atleast_1d(np.asarray(cols[k], dtype=float))
                arr[: len(col), j] = col
            p = d / f"{r.key}_{name}.csv"
            np.savetxt(p, arr, delimiter=",", header=",".join(keys), comments="", fmt="%.8g")
            paths.append(p)
    return paths


def write_metrics(results: list, out: Path, extra: dict | None = None) -> Path:
    """metrics.json: every result's groups merged, plus `extra` (run information)."""
    merged: dict[str, dict] = {}
    for r in results:
        for group, vals in r.metrics.items():
            merged.setdefault(group, {}).update(vals)
    if extra:
        merged["run"] = extra
    p = out / "metrics.json"
    p.write_text(json.dumps(json_safe(merged), indent=2, sort_keys=False) + "\n")
    return p


# --- the report as sections: `reproduce --only X` replaces X's section and keeps the rest ----------

#: Directory (inside the report) of one JSON per experiment: what its section shows and which files it owns.
SECTIONS_DIR = "sections"


def _section(r, out: Path, run_info: dict, traces: list[Path]) -> dict:
    figs = [Path(f) for f in r.figures]
    owned = [f.name for f in figs] + [f"traces/{p.name}" for p in traces]
    owned += [f"print/{f.name}" for f in figs if (out / "print" / f.name).exists()]
    return {
        "key": r.key,
        "title": r.title,
        "caption": r.caption,
        "claim": r.claim,
        "holds": r.holds,
        "verdict": r.verdict,
        "metrics": json_safe(r.metrics),
        "figures": [f.name for f in figs],
        "tables": list(getattr(r, "tables", []) or []),
        "captions": {f.stem: r.captions.get(f.stem) or FIGURE_CAPTIONS.get(f.stem) or "" for f in figs},
        "files": owned,
        "run": json_safe(run_info),
    }


def write_report(results: list, out: Path, run_info: dict, order=()) -> Path:
    """Write the results' sections, traces and figures into `out` and rebuild index.html and
    metrics.json from every section there: an experiment not run now keeps its section, its
    figures and its numbers; one run now has files it no longer makes removed.

    `results` are `pneutune.experiments.base.ExperimentResult`s (the report draws what the
    experiments return and imports none of them); `order` the experiment keys in report order
    (see `load_sections`)."""
    out = Path(out)
    sec_dir = out / SECTIONS_DIR
    sec_dir.mkdir(parents=True, exist_ok=True)
    for r in results:
        traces = write_traces([r], out)
        new = _section(r, out, run_info, traces)
        old_path = sec_dir / f"{r.key}.json"
        if old_path.exists():
            try:
                old = json.loads(old_path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                old = {}
            for name in set(old.get("files", [])) - set(new["files"]):
                stale = out / name
                if stale.is_file() and stale.resolve().is_relative_to(out.resolve()):
                    stale.unlink()
        _write_atomic(old_path, json.dumps(new, indent=1) + "\n")
    sections = load_sections(out, order)
    metrics: dict[str, dict] = {}
    for sec in sections:
        for group, vals in sec["metrics"].items():
            metrics.setdefault(group, {}).update(vals)
    metrics["run"] = dict(json_safe(run_info), sections={s["key"]: s["run"] for s in sections})
    _write_atomic(out / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    return write_index_sections(sections, out, run_info)


def load_sections(out: Path, order=()) -> list[dict]:
    """The sections stored in `out`, in the order of the keys `order` (sections of other keys — experiments
    no longer known — are left out); with no `order`, every stored section, by key."""
    keys = list(order) or sorted(p.stem for p in (Path(out) / SECTIONS_DIR).glob("*.json"))
    found = []
    for key in keys:
        p = Path(out) / SECTIONS_DIR / f"{key}.json"
        if p.exists():
            try:
                found.append(json.loads(p.read_text(encoding="utf-8")))
            except (OSError, ValueError):
                continue  # a section that cannot be read is rebuilt by the next run of its experiment
    return found


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


def run_description(info: dict) -> str:
    """``full run · noise seed 0 · 41.2 s wall time`` from a run's information."""
    parts = ["quick run (--quick: shortened)" if info.get("quick") else "full run"]
    if "seed" in info:
        parts.append(f"noise seed {info['seed']}")
    if info.get("wall_time_s") is not None:
        parts.append(f"{fmt(float(info['wall_time_s']))} s wall time")
    if info.get("interrupted"):
        parts.append("stopped early (an experiment failed or was interrupted)")
    if info.get("only"):
        parts.append(f"experiments run: {', '.join(info['only'])}")
    return " · ".join(parts)


def _same_run(a: dict, b: dict) -> bool:
    """Whether two sections' run information describe the same reproduction (provenance is said once)."""
    keys = ("quick", "seed", "wall_time_s", "interrupted", "only")
    return all(a.get(k) == b.get(k) for k in keys)


def _label(key: str) -> str:
    """A metrics.json key as a reader's words (no underscores: they are the code's names, not a reader's)."""
    return metric_label(key).replace("_", " ")


def _metrics_table(metrics: dict[str, dict]) -> list[str]:
    """The section's numbers, key by key: for the sections that hand the report no matrix."""
    rows = ["<table><tr><th>metric</th><th>value</th></tr>"]
    many = len(metrics) > 1
    missing = False
    for group, vals in metrics.items():
        if many:
            rows.append(f"<tr><th colspan='2'>{html.escape(GROUP_NAMES.get(group, group.replace('_', ' ')))}</th></tr>")
        for k, v in vals.items():
            text = fmt(v)
            missing |= text == MISSING
            rows.append(f"<tr><td>{html.escape(_label(k))}</td><td>{html.escape(text)}</td></tr>")
    rows.append("</table>")
    if missing:
        rows.append(f"<p class='tnote'>{MISSING}: not defined for this run (see the definitions above)</p>")
    return rows


def _paper_table(key: str, metrics: dict[str, dict]) -> list[str]:
    rows = PAPER_ROWS.get(key)
    if not rows:
        return []
    out = ["<table class='paper'><tr><th>beside the paper</th><th>the paper</th><th>pneutune's twin</th></tr>"]
    for what, paper, ours in rows:
        try:
            mine = ours(metrics)
        except Exception:  # noqa: BLE001 - a missing number shows as a dash, not a broken report
            mine = MISSING
        out.append(f"<tr><td>{html.escape(what)}</td><td>{html.escape(paper)}</td><td>{html.escape(mine)}</td></tr>")
    out.append("</table>")
    return out


def _figure_label(stem: str) -> str:
    """``fig09`` -> ``Fig. 9. `` (the paper's numbering); a study's own figure has no number."""
    if stem.startswith("fig") and stem[3:].isdigit():
        return f"<strong>Fig. {int(stem[3:])}.</strong> "
    return ""


def write_index_sections(sections: list[dict], out: Path, run_info: dict) -> Path:
    """index.html from stored sections: the run's provenance once at the top; per section its caption,
    claim, a two-sentence verdict, the paper's numbers beside ours, its matrices (or its numbers key by
    key), and each figure (embedded, so the page stands alone, with a link to its print copy)."""
    all_metrics: dict[str, dict] = {}
    for sec in sections:
        for group, vals in sec["metrics"].items():
            all_metrics.setdefault(group, {}).update(vals)
    failed = [s["title"] for s in sections if s["holds"] is False]
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>",
        "<meta name='viewport' content='width=device-width, initial-scale=1'>",
        "<title>pneutune — reproduction of Richardson, Plummer &amp; Brown</title>",
        f"<style>{_CSS}{_PRINT_CSS}</style></head><body>",
        "<h1>pneutune reproduction</h1>",
        "<p>Richardson, Plummer &amp; Brown, <em>Self-Tuning Control of a Low-Friction Pneumatic Actuator "
        "Under the Influence of Gravity</em>: every figure, reproduced on pneutune's physics twin of the rig.</p>",
        f"<p class='na'>pneutune {html.escape(__version__)} · {html.escape(run_description(run_info))}. "
        "Every number of the page is in <a href='metrics.json'>metrics.json</a>, every trace in traces/.</p>",
        f"<p><strong>Definitions.</strong> {html.escape(DEFINITIONS)} Numbers to {SIG_WORDS}; "
        f"{MISSING}: a value that does not exist for that run (a footnote says why).</p>",
    ]
    if failed:
        parts.append(f"<p class='no'>Claims that do not hold: {html.escape('; '.join(failed))}.</p>")
    parts.append("<h2 class='first'>Summary</h2><table><tr><th>experiment</th><th>claim</th><th>verdict</th></tr>")
    for s in sections:
        parts.append(
            f"<tr><td><a href='#{html.escape(s['key'])}'>{html.escape(s['title'])}</a></td>"
            f"<td>{html.escape(s['claim'])}</td><td>{_badge(s['holds'])}</td></tr>"
        )
    parts.append("</table>")
    for s in sections:
        parts.append(f"<h2 id='{html.escape(s['key'])}'>{html.escape(s['title'])}</h2>")
        if not _same_run(s.get("run", {}), run_info):
            parts.append(
                f"<p class='na'>This section is from an earlier run: {html.escape(run_description(s['run']))}.</p>"
            )
        own = s.get("captions", {})
        if any(own.get(Path(n).stem) for n in s["figures"]) or not s["figures"]:
            parts.append(f"<p>{html.escape(s['caption'])}</p>")  # the whole experiment; each figure has its own
        parts.append(f"<p class='claim'><strong>Claim.</strong> {html.escape(s['claim'])}</p>")
        parts.append(f"<p><strong>Verdict:</strong> {_badge(s['holds'])} — {html.escape(s['verdict'])}</p>")
        parts.extend(_paper_table(s["key"], all_metrics))
        tables = s.get("tables") or []
        if tables:
            shown, more = [m for m in tables if not m.get("folded")], [m for m in tables if m.get("folded")]
            parts.extend(matrix_html(m) for m in shown)
            if more:
                parts.append(
                    f"<details><summary>{len(more)} more table{'s' if len(more) > 1 else ''}: "
                    f"{html.escape('; '.join(m['title'] for m in more))}</summary>"
                )
                parts.extend(matrix_html(m) for m in more)
                parts.append("</details>")
        else:
            parts.extend(_metrics_table(s["metrics"]))
        for name in s["figures"]:
            png = out / name
            if not png.exists():
                parts.append(
                    f"<p class='no'>{html.escape(name)} is missing: run "
                    f"<code>pneutune reproduce --only {html.escape(s['key'])}</code> again.</p>"
                )
                continue
            data = base64.b64encode(png.read_bytes()).decode("ascii")
            stem = Path(name).stem
            cap = s.get("captions", {}).get(stem) or s["caption"]
            has_print = (out / "print" / name).exists()
            link = f" <a href='print/{html.escape(name)}'>print resolution ({PRINT_DPI} dpi)</a>" if has_print else ""
            print_attr = f" data-print='print/{html.escape(name)}'" if has_print else ""
            parts.append(
                f"<figure><img alt='{html.escape(stem)}'{print_attr} src='data:image/png;base64,{data}'>"
                f"<figcaption>{_figure_label(stem)}{html.escape(cap)}{link}</figcaption></figure>"
            )
    parts.append("</body></html>\n")
    p = out / "index.html"
    _write_atomic(p, "\n".join(parts))
    return p


#: Words of the code a reader must not meet in the report's text: issue numbers, calls, snake_case and dotted
#: names, code quotes.
INTERNAL_NAMES = {
    "issue number": r"\bissue \d+",
    "a call": r"\b[a-z_]+\([^)]*\)",
    "a snake_case name": r"\b[a-z0-9]+_[a-z0-9_]+\b",
    "a module": r"\bpneutune\.[a-z_]+",
    "code quotes": r"`",
}


def reader_problems(page: str) -> dict[str, list[str]]:
    """What a reviewer should not read in a report page: None / True / False / nan / inf in a table cell,
    None / False / nan / inf in the text, a name from the code (`INTERNAL_NAMES`); {} when the page is clean."""
    body = re.sub(r"<(style|script)\b.*?</\1>", " ", page, flags=re.S)
    text = html.unescape(re.sub(r"<[^>]+>", " ", body))
    cells = [
        html.unescape(re.sub(r"<[^>]+>", " ", c)).strip()
        for c in re.findall(r"<t[dh]\b[^>]*>(.*?)</t[dh]>", body, flags=re.S)
    ]
    found = {
        "cell": [c for c in cells if re.search(r"\b(None|True|False|nan|NaN|inf)\b", c)],
        "text": sorted(set(re.findall(r"\b(None|nan|NaN|inf|False)\b", text))),
    }
    for what, pat in INTERNAL_NAMES.items():
        found[what] = sorted(set(re.findall(pat, text)))
    return {k: v for k, v in found.items() if v}


#: The precision of the report's numbers, in words.
SIG_WORDS = f"{SIG} significant figures"


#: metrics.json group -> heading in a section's metric table (where a section has several groups).
GROUP_NAMES = {
    "identified": "identified model (eq. 11, from Fig. 5's data)",
    "fig05": "Fig. 5 step response",
    "fig07": "Fig. 7 step response",
    "fig09": "Fig. 9, the paper's self-tuner (after the first steps)",
    "fig09_default": "Fig. 9, the default self-tuner (after the first steps)",
    "fig10_12": "Figs. 10–12, the estimates",
}
