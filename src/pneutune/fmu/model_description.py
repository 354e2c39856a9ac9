"""modelDescription.xml (FMI 2.0 and 3.0, co-simulation) and the C header model_vars.h from one variable table."""

from __future__ import annotations

import hashlib
import json
from xml.sax.saxutils import quoteattr

from pneutune.fmu.variables import UNITS, Var, value_references

FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
CAUSALITY_CODES = {"independent": 0, "parameter": 1, "calculatedParameter": 2, "input": 3, "output": 4, "local": 5}


def _fmt(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))  # shortest repr: parses back to the same double


def guid(kind: str, fmi_version: str, variables: list[Var], extra: dict, version: str) -> str:
    """A GUID (FMI 2) / instantiation token (FMI 3) that changes with anything the binary depends on:
    the variables, their start values (the parameters' defaults), the resolved configuration, the version."""
    blob = json.dumps(
        {
            "kind": kind,
            "fmi": fmi_version,
            "version": version,
            "extra": extra,
            "vars": [
                [v.name, v.type, v.causality, v.variability, v.unit, _fmt(v.start) if v.start is not None else None]
                for v in variables
            ],
        },
        sort_keys=True,
    )
    h = hashlib.sha256(blob.encode()).hexdigest()
    return f"{{{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}}}"


def _units_xml(variables: list[Var]) -> list[str]:
    used = sorted({v.unit for v in variables if v.unit})
    lines = ["  <UnitDefinitions>"]
    for name in used:
        spec = dict(UNITS[name])
        attrs = " ".join(f'{k}="{_fmt(spec.pop(k))}"' for k in ("kg", "m", "s", "A", "K") if k in spec)
        for k in ("factor", "offset"):
            if k in spec:
                attrs += f' {k}="{_fmt(spec.pop(k))}"'
        lines.append(f"    <Unit name={quoteattr(name)}><BaseUnit {attrs}/></Unit>")
    lines.append("  </UnitDefinitions>")
    return lines


#: The log categories the wrappers log under (fmi2_wrapper.c / fmi3_wrapper.c `LOG_*`), FMI 2 / 3 <LogCategories>.
LOG_CATEGORIES = {
    "logStatusError": "a call returned an error or discard: the reason (function, variable, value, range)",
    "logStatusWarning": "a call returned a warning",
    "logAll": "every state change and every step (debug logging on)",
}


def _log_categories_xml() -> list[str]:
    return (
        ["  <LogCategories>"]
        + [f"    <Category name={quoteattr(k)} description={quoteattr(d)}/>" for k, d in LOG_CATEGORIES.items()]
        + ["  </LogCategories>"]
    )


def _range_attrs(v: Var) -> str:
    """min/max attributes of a variable (FMI's are inclusive; an open end is checked by the setter too)."""
    out = ""
    if v.min is not None:
        out += f' min="{_fmt(v.min)}"'
    if v.max is not None:
        out += f' max="{_fmt(v.max)}"'
    return out


def _outputs(variables: list[Var], feedthrough: tuple[str, ...]):
    return [v for v in variables if v.causality == "output"], [v for v in variables if v.name in feedthrough]


def model_description(
    *,
    model_identifier: str,
    model_name: str,
    description: str,
    fmi_version: str,
    variables: list[Var],
    guid_text: str,
    version: str,
    step_size: float,
    stop_time: float,
    source_files: list[str],
    feedthrough: tuple[str, ...] = (),
    fixed_internal_step: float | None = None,
) -> str:
    """The XML text. `feedthrough`: the inputs every output depends on directly (none for the plant);
    `fixed_internal_step`: the FMU's own fixed step (s), FMI 3's ``fixedInternalStepSize`` (the controller's
    sample time)."""
    tool = f"pneutune {version}"
    if fmi_version == "2":
        head = _fmi2_head(model_identifier, model_name, description, guid_text, version, tool, source_files)
        x = head + _units_xml(variables) + _log_categories_xml() + [_default_experiment(stop_time, step_size)]
        x += _fmi2_variables(variables, feedthrough)
        x.append("</fmiModelDescription>")
        return "\n".join(x) + "\n"
    if fmi_version != "3":
        raise ValueError(f"fmi_version must be '2' or '3', got {fmi_version!r}")
    head = _fmi3_head(model_identifier, model_name, description, guid_text, version, tool, fixed_internal_step)
    x = head + _units_xml(variables) + _log_categories_xml() + [_default_experiment(stop_time, step_size)]
    x += _fmi3_variables(variables, feedthrough)
    x.append("</fmiModelDescription>")
    return "\n".join(x) + "\n"


def _default_experiment(stop_time: float, step_size: float) -> str:
    """The DefaultExperiment element (the same in FMI 2 and 3)."""
    return f'  <DefaultExperiment startTime="0.0" stopTime="{_fmt(stop_time)}" stepSize="{_fmt(step_size)}"/>'


def _fmi2_head(
    model_identifier: str,
    model_name: str,
    description: str,
    guid_text: str,
    version: str,
    tool: str,
    source_files: list[str],
) -> list[str]:
    """FMI 2: the XML declaration, the opening fmiModelDescription tag and the CoSimulation element with the
    source files."""
    return (
        [
            '<?xml version="1.0" encoding="UTF-8"?>',
            f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(model_name)} guid="{guid_text}" '
            f'description={quoteattr(description)} author="pneutune" version={quoteattr(version)} '
            f'generationTool={quoteattr(tool)} variableNamingConvention="flat" numberOfEventIndicators="0">',
            f'  <CoSimulation modelIdentifier="{model_identifier}" needsExecutionTool="false" '
            'canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" '
            'maxOutputDerivativeOrder="0" canRunAsynchronuously="false" '
            'canBeInstantiatedOnlyOncePerProcess="false" '
            'canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false" '
            'providesDirectionalDerivative="false">',
            "    <SourceFiles>",
        ]
        + [f'      <File name="{f}"/>' for f in source_files]
        + ["    </SourceFiles>", "  </CoSimulation>"]
    )


def _fmi2_variables(variables: list[Var], feedthrough: tuple[str, ...]) -> list[str]:
    """FMI 2: ModelVariables (one ScalarVariable each) and ModelStructure (outputs with their dependencies,
    initial unknowns), variables named by their 1-based index."""
    vr = value_references(variables)
    outputs, deps = _outputs(variables, feedthrough)
    initial_unknowns = [v for v in variables if v.causality in ("output", "calculatedParameter")]
    index = {v.name: i + 1 for i, v in enumerate(variables)}  # FMI 2: 1-based position in ModelVariables
    x = ["  <ModelVariables>"]
    for v in variables:
        attrs = (
            f'name="{v.name}" valueReference="{vr[v.name]}" description={quoteattr(v.description)} '
            f'causality="{v.causality}" variability="{v.variability}"'
        )
        if v.causality == "parameter" or v.causality == "input":
            attrs += ' initial="exact"' if v.causality == "parameter" else ""
        elif v.causality in ("output", "calculatedParameter"):
            attrs += ' initial="calculated"'
        inner = []
        if v.unit:
            inner.append(f'unit="{v.unit}"')
        if v.start is not None:
            inner.append(f'start="{_fmt(v.start)}"')
        rng = _range_attrs(v).strip()
        if rng:
            inner.append(rng)
        x.append(
            f"    <ScalarVariable {attrs}><{v.type} {' '.join(inner)}/></ScalarVariable>".replace(
                f"<{v.type} />", f"<{v.type}/>"
            )
        )
    x.append("  </ModelVariables>")
    x.append("  <ModelStructure>")
    x.append("    <Outputs>")
    dep = " ".join(str(index[d.name]) for d in deps)
    for v in outputs:
        x.append(f'      <Unknown index="{index[v.name]}" dependencies="{dep}"/>')
    x.append("    </Outputs>")
    x.append("    <InitialUnknowns>")
    for v in initial_unknowns:
        x.append(f'      <Unknown index="{index[v.name]}"/>')
    x.append("    </InitialUnknowns>")
    x.append("  </ModelStructure>")
    return x


def _fmi3_head(
    model_identifier: str,
    model_name: str,
    description: str,
    guid_text: str,
    version: str,
    tool: str,
    fixed_internal_step: float | None = None,
) -> list[str]:
    """FMI 3: the XML declaration, the opening fmiModelDescription tag and the CoSimulation element."""
    fixed = f' fixedInternalStepSize="{_fmt(fixed_internal_step)}"' if fixed_internal_step else ""
    return [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="3.0" modelName={quoteattr(model_name)} instantiationToken="{guid_text}" '
        f'description={quoteattr(description)} author="pneutune" version={quoteattr(version)} '
        f'generationTool={quoteattr(tool)} variableNamingConvention="flat">',
        f'  <CoSimulation modelIdentifier="{model_identifier}" needsExecutionTool="false" '
        'canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="false" canSerializeFMUState="false" '
        'providesDirectionalDerivatives="false" providesAdjointDerivatives="false" '
        'canHandleVariableCommunicationStepSize="true" maxOutputDerivativeOrder="0" hasEventMode="false" '
        'canReturnEarlyAfterIntermediateUpdate="false" providesIntermediateUpdate="false" '
        f'providesEvaluateDiscreteStates="false"{fixed}/>',
    ]


def _fmi3_variables(variables: list[Var], feedthrough: tuple[str, ...]) -> list[str]:
    """FMI 3: ModelVariables (one typed element each) and ModelStructure (outputs with their dependencies,
    initial unknowns), variables named by their value reference."""
    vr = value_references(variables)
    outputs, deps = _outputs(variables, feedthrough)
    initial_unknowns = [v for v in variables if v.causality in ("output", "calculatedParameter")]
    x = ["  <ModelVariables>"]
    for v in variables:
        t = FMI3_TYPES[v.type]
        attrs = (
            f'name="{v.name}" valueReference="{vr[v.name]}" description={quoteattr(v.description)} '
            f'causality="{v.causality}" variability="{v.variability}"'
        )
        if v.causality == "parameter":
            attrs += ' initial="exact"'
        elif v.causality in ("output", "calculatedParameter"):
            attrs += ' initial="calculated"'
        if v.unit:
            attrs += f' unit="{v.unit}"'
        if v.start is not None:
            attrs += f' start="{_fmt(v.start)}"'
        attrs += _range_attrs(v)
        x.append(f"    <{t} {attrs}/>")
    x.append("  </ModelVariables>")
    x.append("  <ModelStructure>")
    dep = " ".join(str(vr[d.name]) for d in deps)
    for v in outputs:
        x.append(f'    <Output valueReference="{vr[v.name]}" dependencies="{dep}"/>')
    for v in initial_unknowns:
        x.append(f'    <InitialUnknown valueReference="{vr[v.name]}"/>')
    x.append("  </ModelStructure>")
    return x


def build_description(model_identifier: str, source_files: list[str]) -> str:
    """sources/buildDescription.xml (FMI 3): how to compile the source FMU."""
    x = (
        [
            '<?xml version="1.0" encoding="UTF-8"?>',
            '<fmiBuildDescription fmiVersion="3.0">',
            f'  <BuildConfiguration modelIdentifier="{model_identifier}">',
            '    <SourceFileSet language="C99">',
        ]
        + [f'      <SourceFile name="{f}"/>' for f in source_files]
        + [
            "    </SourceFileSet>",
            '    <Library name="m" external="true" description="the C maths library (libm)"/>',
            "  </BuildConfiguration>",
            "</fmiBuildDescription>",
        ]
    )
    return "\n".join(x) + "\n"


def _c_double(value: float) -> str:
    r = repr(float(value))
    if r in ("inf", "-inf", "nan"):
        return {"inf": "HUGE_VAL", "-inf": "(-HUGE_VAL)", "nan": "NAN"}[r]
    return r if any(c in r for c in ".eE") else r + ".0"


def model_vars_header(
    model_identifier: str,
    guid_text: str,
    variables: list[Var],
    feedthrough: bool,
    defines: dict[str, float] | None = None,
) -> str:
    """model_vars.h: the index macros, counts, start values and causalities of the variable table."""
    by = {t: [v for v in variables if v.type == t] for t in ("Real", "Integer", "Boolean")}
    nr, ni, nb = (len(by[t]) for t in ("Real", "Integer", "Boolean"))
    x = [
        "/* model_vars.h -- written by pneutune.fmu from the variable table that also writes",
        "   modelDescription.xml: do not edit. */",
        "#ifndef PT_MODEL_VARS_H",
        "#define PT_MODEL_VARS_H",
        "#include <math.h>",
        f'#define MODEL_IDENTIFIER "{model_identifier}"',
        f'#define MODEL_GUID "{guid_text}"',
        f"#define N_REAL {nr}",
        f"#define N_INT {ni}",
        f"#define N_BOOL {nb}",
        "#define VR_INT0 N_REAL",
        "#define VR_BOOL0 (N_REAL + N_INT)",
        f"#define HAS_FEEDTHROUGH {1 if feedthrough else 0}",
    ]
    for name, value in (defines or {}).items():
        x.append(f"#define {name} {_c_double(value)}")
    for t in ("Real", "Integer", "Boolean"):
        if by[t]:
            x.append("enum { " + ", ".join(f"{v.c_name} = {i}" for i, v in enumerate(by[t])) + " };")
    x.append("#ifdef FMU_VAR_TABLES")

    def start(v):
        if v.start is None:
            return "0" if v.type != "Real" else "0.0"
        if v.type == "Real":
            return _c_double(v.start)
        return str(int(v.start))

    def bound(v, side):
        b = v.min if side == "min" else v.max
        if b is None:
            return "(-HUGE_VAL)" if side == "min" else "HUGE_VAL"
        return _c_double(b)

    for t, ctype, tab in (("Real", "double", "REAL"), ("Integer", "int", "INT"), ("Boolean", "int", "BOOL")):
        vals = [start(v) for v in by[t]] or ["0"]
        caus = [str(CAUSALITY_CODES[v.causality]) for v in by[t]] or ["0"]
        names = [f'"{v.name}"' for v in by[t]] or ['""']
        x.append(f"static const {ctype} {tab}_START[] = {{{', '.join(vals)}}};")
        x.append(f"static const unsigned char {tab}_CAUS[] = {{{', '.join(caus)}}};")
        x.append(f"static const char *const {tab}_NAME[] = {{{', '.join(names)}}};")
        if t != "Boolean":  # the declared ranges (as doubles) and which ends are open, checked by the setters
            x.append(f"static const double {tab}_MIN[] = {{{', '.join(bound(v, 'min') for v in by[t]) or '0'}}};")
            x.append(f"static const double {tab}_MAX[] = {{{', '.join(bound(v, 'max') for v in by[t]) or '0'}}};")
            opens = [str((1 if v.min_open else 0) | (2 if v.max_open else 0)) for v in by[t]] or ["0"]
            x.append(f"static const unsigned char {tab}_OPEN[] = {{{', '.join(opens)}}};")
    x += ["#endif", "#endif", ""]
    return "\n".join(x)
