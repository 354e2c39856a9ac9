"""Build FMI 2.0 / 3.0 co-simulation FMUs of the twin (plant) and of the self-tuner (controller).

An FMU is a zip: modelDescription.xml, the C sources (``sources/``: the C core, the model, the FMI
wrapper, the generated ``model_vars.h``, the FMI standard's headers with their licence) and a binary for
this platform (``binaries/linux64/<id>.so`` for FMI 2, ``binaries/x86_64-linux/<id>.so`` for FMI 3),
compiled here with the system C compiler (``$CC``, else ``cc``). docs/fmu.md describes the variables.
"""

from __future__ import annotations

import os
import platform
import shutil
import subprocess
import sys
import tempfile
import zipfile
from importlib import resources
from pathlib import Path
from typing import NamedTuple, cast

from pneutune import __version__
from pneutune.embedded.config_fields import FLAG_FIELDS, X_FIELDS
from pneutune.fmu.model_description import build_description, guid, model_description, model_vars_header
from pneutune.fmu.usage import usage_page
from pneutune.fmu.variables import controller_variables, plant_variables

KINDS = ("plant", "controller")
FMI_VERSIONS = ("2", "3")

#: pt_ffi_str_init's packing -> the pt_str_config member each entry sets: read from the one table
#: (`pneutune.embedded.config_fields`), as pt_ffi.c's unpacking is generated from it.
STR_X_TO_C = {f.name: f.member for f in X_FIELDS}
_X_TYPE = {f.name: f.ctype for f in X_FIELDS}
STR_FLAGS_TO_C = {f.name: f.member for f in FLAG_FIELDS}
_FLAG_CAST = {f.name: "" if f.ctype == "int" else f"({f.ctype})" for f in FLAG_FIELDS}


class BuildError(OSError):
    """The C compiler failed or is missing (the message says which and how)."""


def embedded_dir() -> Path:
    """The C cores and the FMU sources: a source checkout's embedded/ tree, else the copy an installed
    wheel carries (pneutune/_csrc, same layout)."""
    checkout = Path(__file__).resolve().parents[3] / "embedded"
    if (checkout / "fmu" / "fmu_model.h").is_file():
        return checkout
    return Path(str(resources.files("pneutune") / "_csrc"))


def binary_dir(fmi_version: str) -> str:
    """The platform folder of binaries/ for this machine (FMI 2 and FMI 3 names)."""
    machine = platform.machine().lower()
    system = {"linux": "linux", "darwin": "darwin", "win32": "win"}.get(sys.platform, sys.platform)
    if fmi_version == "2":
        bits = "64" if sys.maxsize > 2**32 else "32"
        return f"{system}{bits}"
    arch = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    return f"{arch}-{ {'win': 'windows'}.get(system, system) }"


def _str_configs_header(params, valve_map, str_settings: dict | None = None) -> tuple[str, dict]:
    """str_configs.h: the default (with `str_settings` over it), the paper's and the sealed cylinder's (issue 22:
    `SEAL_SETTINGS`, `str_settings` over them as `SelfTuningController.for_seal` takes them) SelfTuningConfig,
    resolved for this cylinder, as C."""
    from pneutune.control.controllers import PAPER_POLES, PAPER_SETTINGS, SelfTuningConfig
    from pneutune.control.fine_positioning import FinePositioningConfig
    from pneutune.control.self_tuning_config import seal_settings
    from pneutune.embedded import pack_config
    from pneutune.embedded._ffi import STR_FLAGS, STR_X

    # as pneutune.factory builds them for `pneutune simulate`
    configs = {
        "default": SelfTuningConfig(
            sample_time_s=params.sample_time, limits_kpa=valve_map.limits_kpa, **(str_settings or {})
        ),
        "paper": SelfTuningConfig(**{**PAPER_SETTINGS, "limits_kpa": valve_map.limits_kpa, "poles": PAPER_POLES}),
        "seal": SelfTuningConfig(
            sample_time_s=params.sample_time, limits_kpa=valve_map.limits_kpa, **seal_settings(**(str_settings or {}))
        ),
    }
    lines = [
        "/* str_configs.h -- written by pneutune.fmu: the self-tuner's configurations (SelfTuningConfig",
        "   resolved by Python, packed as pneutune.embedded.pack_config). Do not edit. */",
        "#ifndef PT_STR_CONFIGS_H",
        "#define PT_STR_CONFIGS_H",
        "#include <math.h>",
        '#include "pneutune.h"',
    ]
    packed_all = {}
    for name, cfg in configs.items():
        packed = pack_config(cfg)
        packed_all[name] = dict(packed, bumpless_start=bool(cfg.bumpless_start))
        # issue 21: the bumpless start is pt_str_start at the first sample; the preview's horizon 2 + d
        lines.append(f"#define STR_BUMPLESS_{name.upper()} {1 if cfg.bumpless_start else 0}")
        lines.append(f"#define STR_PREVIEW_SAMPLES_{name.upper()} {2 + cfg.delay_samples if cfg.preview else 0}")
        # issue 22: slow tracking by pulses' preview, max(2 + d, track_lead_samples) (SelfTuningController)
        fine = cast(FinePositioningConfig, cfg.fine_settings)  # resolved by the config: never None
        lead = max(2 + cfg.delay_samples, int(fine.track_lead_samples)) if cfg.preview else 0
        lines.append(f"#define STR_LEAD_SAMPLES_{name.upper()} {lead}")
        lines.append(f"static void str_config_{name}(pt_str_config *c)")
        lines.append("{")
        lines.append(f"    pt_str_default_config(c, {packed['x'][0]!r}, {packed['x'][1]!r});")
        for i in range(len(packed["am"])):
            lines.append(f"    c->am[{i}] = {_c(packed['am'][i])};")
        lines.append(f"    c->n_am = {len(packed['am'])}u;")
        for i in range(len(packed["ao"])):
            lines.append(f"    c->ao[{i}] = {_c(packed['ao'][i])};")
        lines.append(f"    c->n_ao = {len(packed['ao'])}u;")
        for key, value in zip(STR_X, packed["x"], strict=False):
            whole = _X_TYPE[key] == "uint32_t"  # issue 22: fine positioning's counts (uint32_t members)
            lines.append(f"    c->{STR_X_TO_C[key]} = {f'{int(value)}u' if whole else _c(value)};")
        for key, value in zip(STR_FLAGS, packed["flags"], strict=False):
            lines.append(f"    c->{STR_FLAGS_TO_C[key]} = {_FLAG_CAST[key]}{int(value)};")
        lines.append("}")
    lines += ["#endif", ""]
    return "\n".join(lines), packed_all


def _c(value: float) -> str:
    r = repr(float(value))
    if r in ("inf", "-inf", "nan"):
        return {"inf": "HUGE_VAL", "-inf": "(-HUGE_VAL)", "nan": "NAN"}[r]
    return r if any(c in r for c in ".eE") else r + ".0"


def compile_binary(sources_dir: Path, model_identifier: str, out_path: Path, cc: str | None = None) -> None:
    """Compile every .c of `sources_dir` into the shared library `out_path` (BuildError on failure)."""
    cc = cc or os.environ.get("CC") or "cc"
    if shutil.which(cc) is None:
        raise BuildError(f"no C compiler: {cc!r} is not on PATH (set $CC); the FMU needs a binary for this platform")
    srcs = sorted(str(p) for p in sources_dir.glob("*.c"))
    cmd = [
        cc,
        "-std=c99",
        "-O2",
        "-ffp-contract=off",
        "-fPIC",
        "-shared",
        "-fvisibility=hidden",
        f"-I{sources_dir}",
        "-o",
        str(out_path),
        *srcs,
        "-lm",
    ]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise BuildError(f"compiling the FMU {model_identifier} failed ({' '.join(cmd)}):\n{res.stderr.strip()}")


def _with_starts(variables: list, starts: dict) -> list:
    """The variable table with other start values for some parameters or inputs (checked by name)."""
    import dataclasses

    settable = {v.name: v for v in variables if v.causality in ("parameter", "input")}
    unknown = sorted(set(starts) - set(settable))
    if unknown:
        raise ValueError(f"starts: {', '.join(unknown)} not a parameter or input (one of {', '.join(settable)})")
    return [dataclasses.replace(v, start=starts[v.name]) if v.name in starts else v for v in variables]


def _cylinder_params(cylinder: str):
    from pneutune.rig import preset

    return preset(cylinder)


def export_fmu(
    kind: str,
    out_dir,
    *,
    cylinder: str = "airpel",
    fmi_version: str = "2",
    cc: str | None = None,
    stop_time_s: float = 20.0,
    str_settings: dict | None = None,
    starts: dict | None = None,
) -> Path:
    """Build the `kind` ("plant" or "controller") FMU for a cylinder preset into `out_dir`; its path.

    `starts`: start values over the defaults, by variable name (e.g. the system's plant ``{"noise": False}``); a
    name that is not a parameter or input of the FMU is a ValueError.

    `str_settings`: `SelfTuningConfig` arguments over the controller's default configuration (e.g. issue 21's
    ``{"bumpless_start": True, "preview": True}``); its GUID changes with them.

    The FMU file is ``pneutune_<kind>_<cylinder>_fmi<version>.fmu`` and its model identifier
    ``pneutune_<kind>_<cylinder>`` (the binary's name).
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    fmi_version = str(fmi_version)
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"fmi_version must be 2 or 3, got {fmi_version!r}")
    params = _cylinder_params(cylinder)
    ident = f"pneutune_{kind}_{cylinder.replace('-', '_')}"
    src = embedded_dir()
    if not (src / "fmu" / "fmu_model.h").is_file():
        raise BuildError(
            f"the FMU's C sources are not here ({src / 'fmu'}): install pneutune from a wheel or run "
            "from a source checkout"
        )
    files = _common_files(src, fmi_version)
    model = (
        _plant_model(params, cylinder, src)
        if kind == "plant"
        else _controller_model(params, cylinder, src, str_settings)
    )
    files.update(model.files)
    variables = _with_starts(model.variables, starts) if starts else model.variables
    token = guid(kind, fmi_version, variables, model.extra, __version__)
    files["model_vars.h"] = model_vars_header(ident, token, variables, bool(model.feedthrough), model.defines)
    c_files = sorted(n for n in files if n.endswith(".c"))
    md = model_description(
        model_identifier=ident,
        model_name=ident,
        description=model.description,
        fmi_version=fmi_version,
        variables=variables,
        guid_text=token,
        version=__version__,
        step_size=params.sample_time,
        stop_time=stop_time_s,
        source_files=c_files,
        feedthrough=model.feedthrough,
        fixed_internal_step=model.fixed_step,
    )
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fmu_path = out_dir / f"pneutune_{kind}_{cylinder.replace('-', '_')}_fmi{fmi_version}.fmu"
    usage = usage_page(kind, ident, model.description, variables, __version__)
    _package(fmu_path, files, md, usage, ident, fmi_version, c_files, cc)
    return fmu_path


class _Model(NamedTuple):
    """What one kind of FMU adds to the common files: its sources, variables, GUID inputs and description."""

    files: dict[str, str | Path]
    variables: list
    extra: dict
    defines: dict[str, float]
    feedthrough: tuple[str, ...]
    fixed_step: float | None
    description: str


def _common_files(src: Path, fmi_version: str) -> dict[str, str | Path]:
    """The sources every FMU carries: the FMI standard's headers and licence, the wrapper, pneutune.h."""
    fmu_src = src / "fmu"
    files: dict[str, str | Path] = {}
    for h in sorted((fmu_src / "include").glob(f"fmi{fmi_version}*.h")):
        files[h.name] = h
    files[f"LICENSE-FMI{fmi_version}.txt"] = fmu_src / "include" / f"LICENSE-FMI{fmi_version}.txt"
    files["fmu_model.h"] = fmu_src / "fmu_model.h"
    files[f"fmi{fmi_version}_wrapper.c"] = fmu_src / f"fmi{fmi_version}_wrapper.c"
    files["pneutune.h"] = src / "include" / "pneutune.h"
    files["LICENSE-pneutune.txt"] = src / "LICENSE" if (src / "LICENSE").is_file() else src.parent / "LICENSE"
    return files


def _plant_model(params, cylinder: str, src: Path) -> _Model:
    """The plant FMU: the C twin (pt_rig) and its model, starting settled at the balance."""
    from pneutune.control.valves import ValveMap

    vm = ValveMap.for_rig(params, choked=False)  # what Rig.reset starts from
    bal_volts = ValveMap.for_rig(params).volts(params.nominal_balance_kpa)
    files: dict[str, str | Path] = {
        "pt_rig.h": src / "include" / "pt_rig.h",
        "pt_rig.c": src / "src" / "pt_rig.c",
        "plant_model.c": src / "fmu" / "plant_model.c",
    }
    description = (
        f"pneutune physics twin of the {params.name} cylinder rig (Richardson, Plummer & Brown): "
        "two VY1100 regulators, chambers, piston + load with friction and end stops, sensors"
    )
    variables = plant_variables(params, vm.p_eq_kpa, bal_volts)
    # the plant integrates any step size (docs/fmu.md): no fixed step, no feedthrough
    return _Model(files, variables, {"cylinder": cylinder}, {}, (), None, description)


def _controller_model(params, cylinder: str, src: Path, str_settings: dict | None) -> _Model:
    """The controller FMU: the C core's self-tuner (every file of the core), its configurations and model."""
    from pneutune.control.valves import ValveMap
    from pneutune.embedded._ffi import CORE_SOURCES

    vm = ValveMap.for_rig(params)
    supply_kpa = vm.supply_kpa
    assert supply_kpa is not None  # for_rig takes it from the preset
    text, packed = _str_configs_header(params, vm, str_settings)
    files: dict[str, str | Path] = {"str_configs.h": text}
    for name in (*CORE_SOURCES, "pt_internal.h"):  # the C core, one file per group
        files[name] = src / "src" / name
    files["controller_model.c"] = src / "fmu" / "controller_model.c"
    extra = {"cylinder": cylinder, "str": packed, "p_eq": vm.p_eq_kpa, "rod_gain": vm.rod_gain, "supply": supply_kpa}
    defines = {
        "VM_P_EQ_KPA": vm.p_eq_kpa,
        "VM_ROD_GAIN": vm.rod_gain,
        "VM_SUPPLY_KPA": supply_kpa,
        "STR_SAMPLE_TIME_S": params.sample_time,
    }
    feedthrough = ("reference_mm", "position_mm", "reference_ahead_mm", "p1_kpa", "p2_kpa", "reference_lead_mm")
    description = (
        f"pneutune self-tuning controller (C core pt_str_*) for the {params.name} cylinder: "
        "the default robust design, the paper's (parameter paper) or the sealed cylinder's (parameter seal)"
    )
    # it samples on its own grid whatever the communication step
    return _Model(files, controller_variables(params), extra, defines, feedthrough, params.sample_time, description)


def _package(fmu_path: Path, files: dict, md: str, usage: str, ident: str, fmi_version: str, c_files, cc) -> None:
    """Write the sources, modelDescription.xml, the binary compiled from them and the usage page into the zip at
    `fmu_path` (written beside it and moved into place: never a half-written FMU)."""
    with tempfile.TemporaryDirectory(prefix="pneutune-fmu-") as tmp:
        root = Path(tmp)
        (root / "sources").mkdir()
        for name, content in files.items():
            dst = root / "sources" / name
            if isinstance(content, Path):
                shutil.copyfile(content, dst)
            else:
                dst.write_text(content)
        if fmi_version == "3":
            (root / "sources" / "buildDescription.xml").write_text(build_description(ident, c_files))
        (root / "modelDescription.xml").write_text(md)
        bdir = root / "binaries" / binary_dir(fmi_version)
        bdir.mkdir(parents=True)
        suffix = {"win32": ".dll", "darwin": ".dylib"}.get(sys.platform, ".so")
        compile_binary(root / "sources", ident, bdir / f"{ident}{suffix}", cc=cc)
        (root / "documentation").mkdir()
        (root / "documentation" / "index.html").write_text(usage, encoding="utf-8")
        tmp_zip = fmu_path.with_suffix(".fmu.part")
        with zipfile.ZipFile(tmp_zip, "w", zipfile.ZIP_DEFLATED) as z:
            for p in sorted(root.rglob("*")):
                if p.is_file():
                    z.write(p, p.relative_to(root).as_posix())
        os.replace(tmp_zip, fmu_path)
