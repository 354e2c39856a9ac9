"""Reference specs: parse, evaluate, reject."""

import pytest

from pneutune.reference import parse_reference


def test_step_and_sine():
    s = parse_reference("step:10")
    assert s(0.5) == 0.0 and s(1.0) == 10.0
    w = parse_reference("sine:8@0.2")
    assert w(1.25) == pytest.approx(8.0)
    q = parse_reference("square:5@0.5")
    assert q(1.5) == 5.0 and q(2.5) == -5.0
    assert parse_reference(w.spec()) == w


@pytest.mark.parametrize("bad", ["ramp:3", "step", "sine:8", "sine:x@1", "step:1@2", "sine:1@-2", "sine:nan@1"])
def test_bad_specs_name_the_problem(bad):
    with pytest.raises(ValueError, match="reference"):
        parse_reference(bad)
