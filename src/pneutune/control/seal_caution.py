"""The cautious start on a sealed cylinder (issue 22): it ends when fine positioning hands a held load back.

Why (measured on the nominal lip-seal twin from no knowledge with ``fine_positioning=True``, docs/control.md
"Fine positioning at rest"): the cautious start (issue 21) slews the law's reference at a quarter of
``cautious_rate_mm_s`` once the stuck gate has skipped an update (2.5 mm/s), and ends once that reference has
travelled ``cautious_travel_mm`` and met the reference given (or three times as far).  Fine positioning freezes the
law while it holds the load (the law is not stepped, so the slewed reference does not travel) and its hand-back
brings the law's memory to rest at the load (`_kernels.str_fill`: the slew restarts from there).  On a +-2.5 mm
square the slew then never meets a 5 mm step within its 2 s hold and the caution lasted until 11.8-15.2 s (without
the mode: 6.9 s), so the squares judged after 10 s still had slewed steps: the load stuck behind the slow reference,
the integrator wound until the seal broke away, and it slipped 1.5-3.8 mm past (the +-2.5 mm worst overshoot
31-110 % over seeds 0-9 came from these steps and the first jumps after them).  A hand-back after a seal has held
the load is what the caution waits for: the estimator has seen the load move (the hold came after a move) and the
fine mode will make the last approach; so the caution ends there.

Gated on the stuck gate's evidence (`seal_evidence`: the gate has skipped `SEAL_EVIDENCE_SAMPLES` updates in a
row: a seal held the load while the model expected motion), so a load no seal holds (the Airpel, which the fine
mode may still enter on heavy draws) keeps its cautious start: its commands are today's, bit for bit.  The C core
does the same, statement for statement (embedded/src/pt_str.c: `seal_evidence`, `pt_str_fill`).
"""

from __future__ import annotations

from pneutune._typing import njit

#: Consecutive samples the stuck gate must skip before a seal is known (latched): measured on issue 9's envelope
#: (benchmarks/envelope.py, 40 plants, seed 2024, with and without a sample of delay), the Airpel's longest run of
#: consecutive skips is 1-2 samples (its load passes slowly through a reversal), every lip seal's 26-84, and each
#: lip seal reaches 5 within its first 1.5 s; a plain count of skips does not separate them (an Airpel draw skipped
#: 55 updates in 30 s).
SEAL_EVIDENCE_SAMPLES = 5


@njit()
def seal_evidence(run: float, stuck: bool) -> float:
    """The stuck gate's consecutive skips after this sample (`stuck`: it skipped this one), latched once they reach
    `SEAL_EVIDENCE_SAMPLES` (a seal is known for good)."""
    if run >= SEAL_EVIDENCE_SAMPLES:
        return run
    return run + 1.0 if stuck else 0.0


@njit()
def caution_after_fill(cautious: float, samples: float, run: float) -> float:
    """The cautious start's flag after the law's memory is brought to rest at the load (`_kernels.str_fill`):
    `cautious` the flag before, `samples` the samples stepped since reset, `run` the seal evidence
    (`seal_evidence`).  A fill after the first step is fine positioning's hand-back; once a seal is known it
    ends the caution (module docstring); the fill before the first step (the start) keeps it."""
    if samples > 0.0 and run >= SEAL_EVIDENCE_SAMPLES:
        return 0.0
    return cautious
