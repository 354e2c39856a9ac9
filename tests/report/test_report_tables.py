"""The report's one formatting function and its matrices (`pneutune.report.tables`), and the page a reviewer
reads (`pneutune.report.html`): no cell reading None / False / nan, no name from the code, provenance once."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from pneutune.report.html import reader_problems, write_index_sections
from pneutune.report.tables import MISSING, SIG, Line, Matrix, best_columns, fmt, fmt_unit, matrix_html


@pytest.mark.parametrize(
    ("value", "kind", "text"),
    [
        (0.06562, "number", "0.0656"),
        (0.009329, "number", "0.00933"),
        (177.3, "number", "177"),
        (178.0, "number", "178"),
        (2.0, "number", "2.00"),
        (0.9996, "number", "1.00"),  # rounding carries into the next decade
        (-0.75, "number", "-0.750"),
        (1.234e-7, "number", "1.23e-07"),
        (3.0, "count", "3"),
        (240, "number", "240"),  # a Python int is a count
        (0.0, "number", "0"),
        (True, "number", "yes"),
        (0.0, "flag", "no"),
        (None, "number", MISSING),
        (math.nan, "number", MISSING),
        (math.inf, "count", MISSING),
        ("pid", "text", "pid"),
    ],
)
def test_fmt(value, kind, text):
    assert fmt(value, kind) == text


@given(st.floats(min_value=1e-4, max_value=9.9e5, allow_nan=False) | st.floats(min_value=-9.9e5, max_value=-1e-4))
def test_fmt_keeps_sig_significant_figures_and_the_value(x):
    s = fmt(x)
    digits = s.lstrip("-").replace(".", "").lstrip("0")
    # the same significant figures throughout: SIG digits (a whole number above 10**SIG may carry zeros)
    assert len(digits) == SIG or (abs(x) >= 10 ** (SIG - 1) and "." not in s and len(digits) >= SIG)
    assert float(s) == pytest.approx(x, rel=10 ** (1 - SIG))


def test_fmt_unit_and_a_bad_kind():
    assert fmt_unit(12.34, "%") == "12.3 %" and fmt_unit(None, "mm") == MISSING and fmt_unit(1, "") == "1"
    with pytest.raises(ValueError, match="kind 'colour'"):
        fmt(1.0, "colour")


def _matrix(**kw) -> dict:
    return Matrix(
        "RMS error",
        [Line("plant A"), Line("plant B", missing="the run diverged"), Line("settled", "%", better="higher")],
        [Line("default"), Line("PID"), Line("P")],
        [[0.1234, 0.2, 0.1234], [None, 1.5, math.nan], [100.0, 0.0, 50.0]],
        unit="mm",
        marks={(1, 1): "†"},
        notes={"†": "hard failure: a limit cycle on every level"},
        **kw,
    ).to_json()


def test_matrix_best_in_bold_ties_and_direction():
    m = _matrix()
    assert best_columns(m, 0) == {0, 2}  # a tie is bold twice
    assert best_columns(m, 1) == set()  # one number: nothing to compare
    assert best_columns(m, 2) == {0}  # "higher" per row
    assert best_columns(_matrix(compare=[1, 2]), 0) == {2}


def test_matrix_html_units_marks_and_footnotes():
    m = _matrix()
    json.dumps(m, allow_nan=False)  # strict JSON: a section stores it
    page = matrix_html(m)
    assert "<caption>RMS error</caption>" in page  # rows carry their own unit, so the title does not
    assert "settled (%)" in page
    assert page.count("class='best'") == 3
    assert "—<sup>1</sup>" in page and "<sup>1</sup> —: the run diverged" in page
    assert "1.50<sup>†</sup>" in page and "hard failure: a limit cycle" in page
    assert "None" not in page and "nan" not in page
    with pytest.raises(ValueError, match="cells must be 3 rows of 3"):
        Matrix("x", [Line("a")] * 3, [Line("b")] * 3, [[1.0, 2.0, 3.0]])


def test_a_page_from_sections_reads_as_a_reviewer_reads_it(tmp_path):
    run = {"quick": True, "seed": 0, "wall_time_s": 12.34}
    sec = {
        "key": "study",
        "title": "A study",
        "caption": "What it shows.",
        "claim": "A claim.",
        "holds": True,
        "verdict": "One sentence. Two sentences.",
        "metrics": {"study": {"rms_error_mm": 0.06562, "stop_contact_after_2s": False, "last_contact_s": None}},
        "figures": [],
        "captions": {},
        "tables": [_matrix(), dict(_matrix(), title="More", folded=True)],
        "files": [],
        "run": run,
    }
    old = dict(sec, key="old", title="An older study", tables=[], run={"quick": False, "seed": 3, "wall_time_s": 80.0})
    page = write_index_sections([sec, old], tmp_path, run).read_text()
    assert reader_problems(page) == {}, reader_problems(page)
    assert page.count("noise seed 0") == 1  # the run's provenance once, at the top
    assert "This section is from an earlier run: full run · noise seed 3" in page  # and where a section differs
    assert "<details><summary>1 more table: More</summary>" in page
    # the key/value table of a section without matrices: the same formatting
    assert "<td>0.0656</td>" in page and "<td>no</td>" in page and f"<td>{MISSING}</td>" in page


def test_the_checker_sees_what_the_issue_found():
    bad = (
        "<p>issue 9's acceptance, rise_time_bound_s(plant), `commission_fixed`</p>"
        "<table><tr><td>None</td><td>False</td><td>nan</td></tr></table>"
    )
    found = reader_problems(bad)
    assert set(found) == {"cell", "text", "issue number", "a call", "a snake_case name", "code quotes"}
    assert found["cell"] == ["None", "False", "nan"]


def test_pdf_of_a_missing_report_is_one_line_and_exit_2(tmp_path, capsys):
    from pneutune.report import pdf

    assert pdf.main([str(tmp_path / "nowhere" / "index.html")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such page" in err and "Traceback" not in err
    assert pdf.main([str(tmp_path), "--chromium", str(tmp_path / "no-browser")]) == 2  # a folder without a page
