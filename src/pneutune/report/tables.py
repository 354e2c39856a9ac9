"""The report's numbers as a reviewer reads them: one formatting function, and matrices.

`fmt` is the one way a number reaches the report (tables, verdicts, the paper's column): the same
`SIG` significant figures throughout, counts as whole numbers, yes/no for flags, and "—" for a
value that does not exist (None, NaN, ±inf), which a table then explains in a footnote.

`Matrix` is one study's table: rows (plants, cases or metrics) × columns (controllers), the unit
in the header, the best of each row in bold (where "best" means something: `better` is "lower"
or "higher"), marks with their footnotes.  An experiment builds it from its computed results and
hands it to the report as JSON (`Matrix.to_json`), so a section can be redrawn from its stored
JSON alone; `matrix_html` draws it.
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass, field
from typing import Any

#: Significant figures of every number in the report.
SIG = 3
#: What a missing value reads as (a footnote says why).
MISSING = "—"

#: Kinds of value a row or column holds: a measured number, a whole count, a flag, a text.
KINDS = ("number", "count", "flag", "text")


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def fmt(v: Any, kind: str = "number", sig: int = SIG) -> str:
    """`v` as the report shows it: `sig` significant figures (trailing zeros kept, no exponent between
    1e-4 and 1e6), a count as a whole number, a flag as yes/no, a missing value (None, NaN, ±inf) as "—".

    >>> fmt(0.06562), fmt(177.3), fmt(0.009329), fmt(2.0), fmt(3.0, "count"), fmt(None), fmt(True)
    ('0.0656', '177', '0.00933', '2.00', '3', '—', 'yes')
    """
    if kind not in KINDS:
        raise ValueError(f"kind {kind!r}: choose from {', '.join(KINDS)}")
    if v is None:
        return MISSING
    if isinstance(v, bool) or kind == "flag":
        if isinstance(v, float) and not math.isfinite(v):
            return MISSING
        return "yes" if v else "no"
    if isinstance(v, str):
        return v
    if not _finite(v):
        return MISSING
    if kind == "count" or isinstance(v, int):  # a Python int is a count by nature
        return f"{round(v):d}"
    x = float(v)
    if x == 0:
        return "0"
    mag = math.floor(math.log10(abs(x)))
    # rounding may carry into the next decade (0.9996 -> 1.00): take the magnitude of the rounded value
    rounded = float(f"{x:.{sig - 1}e}")
    mag = math.floor(math.log10(abs(rounded))) if rounded else mag
    if mag < -4 or mag >= 6:
        return f"{rounded:.{sig - 1}e}"
    decimals = sig - 1 - mag
    return f"{rounded:.{max(decimals, 0)}f}"


def fmt_unit(v: Any, unit: str = "", kind: str = "number") -> str:
    """`fmt(v)` followed by its unit (none after a missing value or a flag)."""
    s = fmt(v, kind)
    if not unit or s == MISSING or kind == "flag":
        return s
    return f"{s} {unit}"  # "10 %": the project's spacing, as in the definitions


@dataclass
class Line:
    """A row or a column of a matrix: its label, and what its values are where the matrix does not say."""

    label: str
    unit: str | None = None  #: overrides the matrix's unit
    kind: str | None = None  #: overrides the matrix's kind
    better: str | None = None  #: "lower" / "higher" / "" (no best); overrides the matrix's
    missing: str | None = None  #: why a value of this line can be missing (footnote)


@dataclass
class Matrix:
    """One table: `cells[i][j]` is row i, column j.  See the module docstring."""

    title: str
    rows: list[Line]
    columns: list[Line]
    cells: list[list[Any]]
    corner: str = ""  #: header of the row labels (e.g. "plant, amplitude")
    unit: str = ""  #: the values' unit, shown in the title (rows or columns may say their own)
    kind: str = "number"
    better: str = "lower"  #: per row, the best of the compared columns is bold
    compare: list[int] | None = None  #: the columns compared for "best" (default: every column)
    marks: dict[tuple[int, int], str] = field(default_factory=dict)  #: (row, column) -> a mark (†, ‡)
    notes: dict[str, str] = field(default_factory=dict)  #: mark -> footnote
    missing: str = "not measured in this run"  #: why a value is missing, where its line does not say
    note: str = ""  #: one line under the table (how the values were measured)
    folded: bool = False  #: drawn closed under the section's main tables (opened for print)

    def __post_init__(self) -> None:
        if len(self.cells) != len(self.rows) or any(len(r) != len(self.columns) for r in self.cells):
            raise ValueError(f"matrix {self.title!r}: cells must be {len(self.rows)} rows of {len(self.columns)}")
        for line in (*self.rows, *self.columns):
            if line.kind is not None and line.kind not in KINDS:
                raise ValueError(f"matrix {self.title!r}, line {line.label!r}: kind {line.kind!r}")

    def to_json(self) -> dict:
        """The matrix as plain JSON (a section stores it; `matrix_html` draws it)."""

        def line(x: Line) -> dict:
            return {k: v for k, v in vars(x).items() if v is not None}

        def cell(v: Any) -> Any:
            if isinstance(v, bool) or isinstance(v, str) or v is None:
                return v
            return float(v) if _finite(v) else None

        return {
            "title": self.title,
            "corner": self.corner,
            "unit": self.unit,
            "kind": self.kind,
            "better": self.better,
            "compare": self.compare,
            "rows": [line(r) for r in self.rows],
            "columns": [line(c) for c in self.columns],
            "cells": [[cell(v) for v in r] for r in self.cells],
            "marks": [[i, j, m] for (i, j), m in sorted(self.marks.items())],
            "notes": dict(self.notes),
            "missing": self.missing,
            "note": self.note,
            "folded": self.folded,
        }


def _attr(row: dict, col: dict, m: dict, key: str, default: Any) -> Any:
    for src in (row, col):
        if src.get(key) is not None:
            return src[key]
    return m.get(key) if m.get(key) is not None else default


def best_columns(m: dict, i: int) -> set[int]:
    """The columns holding the best value of row `i` of the matrix JSON `m` (ties all bold; none when the
    row has no "better", fewer than two numbers, or every compared value is equal)."""
    row = m["rows"][i]
    compare = m.get("compare")
    cols = range(len(m["columns"])) if compare is None else compare
    vals = {}
    for j in cols:
        col = m["columns"][j]
        better = _attr(row, col, m, "better", "")
        if better not in ("lower", "higher") or _attr(row, col, m, "kind", "number") in ("flag", "text"):
            continue
        v = m["cells"][i][j]
        if _finite(v):
            # compare what is shown: values equal to SIG figures are equal
            vals[j] = float(fmt(v, _attr(row, col, m, "kind", "number")).replace(",", ""))
    if len(vals) < 2 or len(set(vals.values())) < 2:
        return set()
    better = _attr(row, m["columns"][next(iter(vals))], m, "better", "")
    target = min(vals.values()) if better == "lower" else max(vals.values())
    return {j for j, v in vals.items() if v == target}


def matrix_html(m: dict) -> str:
    """One matrix (its JSON, from `Matrix.to_json`) as an HTML table with its footnotes."""
    marks = {(i, j): s for i, j, s in m.get("marks", [])}
    row_units = any(r.get("unit") for r in m["rows"])
    unit = m.get("unit") or ""
    title = html.escape(m["title"]) + (f" ({html.escape(unit)})" if unit and not row_units else "")
    head = [f"<th>{html.escape(m.get('corner') or '')}</th>"]
    for c in m["columns"]:
        cu = c.get("unit")
        head.append(f"<th>{html.escape(c['label'])}{f' ({html.escape(cu)})' if cu else ''}</th>")
    body = []
    missing_notes: dict[str, str] = {}  # footnote text -> its number
    for i, row in enumerate(m["rows"]):
        best = best_columns(m, i)
        ru = row.get("unit")
        label = html.escape(row["label"]) + (f" ({html.escape(ru)})" if ru else "")
        tds = [f"<th scope='row'>{label}</th>"]
        for j, col in enumerate(m["columns"]):
            v = m["cells"][i][j]
            kind = _attr(row, col, m, "kind", "number")
            text = fmt(v, kind)
            sup = ""
            if text == MISSING:
                why = row.get("missing") or col.get("missing") or m.get("missing") or "not measured"
                n = missing_notes.setdefault(why, str(len(missing_notes) + 1))
                sup += f"<sup>{n}</sup>"
            if (i, j) in marks:
                sup += f"<sup>{html.escape(marks[(i, j)])}</sup>"
            cls = " class='best'" if j in best else ""
            tds.append(f"<td{cls}>{html.escape(text)}{sup}</td>")
        body.append("<tr>" + "".join(tds) + "</tr>")
    foot = [f"<sup>{n}</sup> {MISSING}: {html.escape(why)}" for why, n in missing_notes.items()]
    used = {s for s in marks.values()}
    foot += [f"<sup>{html.escape(k)}</sup> {html.escape(v)}" for k, v in m.get("notes", {}).items() if k in used]
    if any(best_columns(m, i) for i in range(len(m["rows"]))):
        foot.insert(0, "<strong>bold</strong>: the best of the row")
    if m.get("note"):
        foot.insert(0, html.escape(m["note"]))
    caption = f"<caption>{title}</caption>"
    notes = f"<p class='tnote'>{' · '.join(foot)}</p>" if foot else ""
    return (
        f"<table class='matrix'>{caption}<thead><tr>{''.join(head)}</tr></thead>"
        f"<tbody>{''.join(body)}</tbody></table>{notes}"
    )
