"""documentation/index.html of an FMU: the usage page a tool user reads inside the FMU (FMI 2.0.4 section 2.1,
FMI 3.0 section 2.5: the ``documentation`` folder), written from the same variable table as modelDescription.xml."""

from __future__ import annotations

from html import escape

from pneutune.fmu.variables import Var

_COMMON = """
<h2>Calling sequence (both FMI versions)</h2>
<p>The FMI state machine is enforced: a call the standard does not allow in the current state returns
<b>Error</b> and logs the reason under the category <code>logStatusError</code> (the state does not change).
Outputs and calculated parameters (the InitialUnknowns) can be read in Initialization Mode: they are computed
there from the parameters set so far and equal what the exit of Initialization Mode gives. Getters in the
Instantiated state are refused (nothing is computed yet). Parameters (variability fixed) are set before the
exit of Initialization Mode, inputs at any time up to termination.</p>
<ul>
<li>A value that is not finite (NaN, inf) is refused by the setter with <b>Error</b>, naming the variable;
a parameter outside its declared <code>min</code>/<code>max</code> likewise, with the value and the range. After an
Error the instance keeps the reason: every further call except the getters, Reset and FreeInstance is refused
with it.</li>
<li>An input outside its declared range at a step (the plant's regulator volts outside 0-10 V) discards the step:
<b>Discard</b>, the state stays at the step's start. FMI 2: Step Failed
(<code>fmi2GetRealStatus(fmi2LastSuccessfulTime)</code>), then Terminate or Reset; FMI 3: still in Step Mode
(<code>lastSuccessfulTime</code> = the step's start): correct the input and step again, or terminate.</li>
<li>Log categories: <code>logStatusError</code> (the reason of an Error or Discard), <code>logStatusWarning</code>,
<code>logAll</code> (state changes and steps, with debug logging on).</li>
<li>Pressures: unit <code>kPa_gauge</code> is gauge pressure (offset 101.325 kPa to absolute);
<code>kPa</code> is a pressure difference.</li>
</ul>
"""

_KIND = {
    "plant": """
<h2>Communication step</h2>
<p>One step holds the two regulator voltages (zero-order hold) and integrates the twin with RK4: a step of
<code>sample_time_s</code> takes <code>substeps</code> sub-steps; another step size h takes
<code>ceil(h / sample_time_s * substeps)</code> sub-steps (a whole multiple n of the sample time: n * substeps).
The readings (<code>position_mm</code>, <code>p1_kpa</code>, <code>p2_kpa</code>, <code>force_n</code>) are
the DAQ chain's:
truth + Gaussian noise, transducer volts, saturation, 16-bit ADC; no direct feedthrough.</p>
<h2>Noise</h2>
<p>The noise is drawn from splitmix64 + Box-Muller seeded by <code>noise_seed</code> (0 .. 2^31-1), not numpy's stream.
Set <code>noise</code> = false for a run without noise: with the controller FMU it reproduces
<code>pneutune simulate --noise off</code> bit for bit.</p>
""",
    "controller": """
<h2>Communication step and sampling</h2>
<p>The controller samples on its own grid t_k = start + k * <code>sample_time_s</code> (FMI 3: the CoSimulation
element's <code>fixedInternalStepSize</code>), whatever the communication step h:</p>
<ul>
<li>h = <code>sample_time_s</code> (recommended): one sample per step. At each communication point the outputs are the
command for the inputs set there (direct feedthrough); the step commits that sample and holds the command.</li>
<li>h = n * <code>sample_time_s</code>: n samples per step, with the inputs held over the step.</li>
<li>h shorter than the sample time: only communication points on the grid sample; between them the outputs hold the
last command and the inputs set there are used at the next grid point. h = Ts/2 with the inputs set on the grid
gives exactly the samples of h = Ts.</li>
</ul>
<h2>A closed loop</h2>
<p>Per sample: read the plant's <code>position_mm</code> (and <code>p1_kpa</code>, <code>p2_kpa</code>), set them and
<code>reference_mm</code> (and <code>reference_ahead_mm</code>, the reference <code>preview_samples</code>
samples ahead) on the controller, read <code>u1_volts</code>, <code>u2_volts</code>, set them on the plant,
then step both. A master that does not know the reference ahead sets <code>use_preview</code> = false. With
<code>track_slow</code> (slow tracking by pulses) set <code>reference_lead_mm</code> too, the reference
<code>lead_samples</code> samples ahead: the FMU keeps the last of them as the tracker's preview.</p>
""",
}


def usage_page(kind: str, ident: str, description: str, variables: list[Var], version: str) -> str:
    """The HTML usage page of the `kind` FMU (``plant`` or ``controller``): how to call it, its step semantics
    and every variable with its causality, unit, start and range."""
    rows = []
    for v in variables:
        rng = ""
        if v.min is not None or v.max is not None:
            lo = "-inf" if v.min is None else f"{v.min:g}"
            hi = "inf" if v.max is None else f"{v.max:g}"
            rng = f"{'(' if v.min_open else '['}{lo}, {hi}{')' if v.max_open else ']'}"
        start = "" if v.start is None else escape(str(v.start))
        rows.append(
            f"<tr><td><code>{escape(v.name)}</code></td><td>{v.causality}</td><td>{v.variability}</td>"
            f"<td>{escape(v.unit or '')}</td><td>{start}</td><td>{rng}</td><td>{escape(v.description)}</td></tr>"
        )
    return (
        "<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>"
        + escape(ident)
        + "</title></head><body>\n"
        + f"<h1>{escape(ident)}</h1>\n<p>{escape(description)}. Built by pneutune {escape(version)}.</p>\n"
        + _KIND[kind]
        + _COMMON
        + "<h2>Variables</h2>\n<table border='1' cellspacing='0' cellpadding='3'>\n"
        + "<tr><th>name</th><th>causality</th><th>variability</th><th>unit</th><th>start</th><th>range</th>"
        + "<th>description</th></tr>\n"
        + "\n".join(rows)
        + "\n</table>\n</body></html>\n"
    )
