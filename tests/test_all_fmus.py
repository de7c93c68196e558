"""Checks every packaged unit in dist/ must pass, whatever its physics."""

from __future__ import annotations

import re
import struct
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from conftest import (
    REPO_ROOT,
    default_experiment,
    dist_fmus,
    fmu_file,
    instantiate_slave,
    model_description,
    simulate_fmpy,
    simulate_libcosim,
    variables,
)

# Both masters call the same binary: any difference beyond rounding is a
# master-dependent bug (input handling, time arithmetic, initialization order).
HARNESS = REPO_ROOT / "target" / "release" / "harness"

RTOL = 1e-9
ATOL = 1e-12


def test_dist_holds_fmus():
    assert dist_fmus(), "dist/ holds no .fmu: run `make fmus` first"


def test_validate_fmu(dist_fmu: Path):
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(dist_fmu))
    assert problems == [], "\n".join(problems)


def test_fmpy_default_experiment_gives_finite_outputs(dist_fmu: Path):
    """fmpy with the DefaultExperiment (fmpy widens its step to keep at most 1000 steps)."""
    _, stop = default_experiment(dist_fmu)
    result = simulate_fmpy(dist_fmu)
    outputs = [v.name for v in variables(dist_fmu, "output")]
    assert outputs, f"{dist_fmu.name} declares no outputs"
    assert set(outputs) <= set(result.dtype.names)
    assert result["time"][0] == 0.0
    assert result["time"][-1] == pytest.approx(stop, rel=1e-12)
    assert len(result) > 10 and np.all(np.diff(result["time"]) > 0)
    for name in outputs:
        values = result[name].astype(float)
        bad = np.flatnonzero(~np.isfinite(values))
        assert bad.size == 0, f"{name} is not finite at t = {result['time'][bad[:5]]}"


def test_libcosim_agrees_with_fmpy(dist_fmu: Path):
    """Same FMU, same fixed step, two masters: the same outputs at every common time point.

    Time points: fmpy communicates at t_n = n*h in floating point; libcosim
    keeps integer nanoseconds and hands the FMU k*h_ns*1e-9. These agree to a
    few ulps, so points are matched by step number; an FMU whose outputs
    depended on such ulps would show here (and that would be a bug too).
    """
    step, stop = default_experiment(dist_fmu)
    ref = simulate_fmpy(dist_fmu, step=step, stop_time=stop)
    cosim = simulate_libcosim(dist_fmu, step=step, stop_time=stop)

    n = round(stop / step) + 1
    assert len(ref) == n
    assert len(cosim["time"]) == n, f"libcosim gave {len(cosim['time'])} samples, expected {n}"
    np.testing.assert_array_equal(cosim["step"], np.arange(n))
    np.testing.assert_allclose(cosim["time"], ref["time"], rtol=0, atol=1e-12 * max(1.0, stop))

    outputs = [v for v in variables(dist_fmu, "output") if v.type in ("Real", "Integer", "Boolean", "Enumeration")]
    compared = 0
    for v in outputs:
        assert v.name in cosim, f"libcosim did not observe output {v.name}"
        a = cosim[v.name].astype(float)
        b = ref[v.name].astype(float)
        rows = slice(1, None) if v.type == "Boolean" else slice(None)  # libcosim shows Booleans from step 1
        np.testing.assert_allclose(a[rows], b[rows], rtol=RTOL, atol=ATOL, err_msg=f"output {v.name}")
        compared += 1
    assert compared == len(outputs) > 0


def test_guid_and_archive_contents(dist_fmu: Path):
    md = model_description(dist_fmu)
    identifier = md.coSimulation.modelIdentifier
    assert identifier == dist_fmu.stem, "dist/<unit>.fmu must hold binaries/linux64/<unit>.so"
    with zipfile.ZipFile(dist_fmu) as z:
        names = set(z.namelist())
        assert {
            "modelDescription.xml",
            f"binaries/linux64/{identifier}.so",
            f"binaries/win64/{identifier}.dll",
            f"binaries/aarch64-linux/{identifier}.so",
            "documentation/index.html",
        } <= names
        html = z.read("documentation/index.html").decode()
    assert len(html) > 200, "documentation/index.html is (nearly) empty"

    # The binary accepts the description's GUID: instantiation succeeds.
    slave, md2, capture = instantiate_slave(dist_fmu)
    try:
        assert slave.component is not None
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slave.terminate()
    finally:
        slave.freeInstance()
    assert md2.guid == md.guid and md.guid.startswith("{") and md.guid.endswith("}")


def test_packaging_is_reproducible(tmp_path: Path):
    """Packaging road twice gives byte-identical FMUs (fixed timestamps, order, GUID)."""
    fmu_file("road")  # the unit exists and has been packaged before
    outs = []
    for name in ("a", "b"):
        out = tmp_path / name
        proc = subprocess.run(
            ["cargo", "run", "--release", "-q", "-p", "fmu-pack", "--", "road", "--out", str(out)],
            cwd=REPO_ROOT,
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 0, proc.stderr[-4000:]
        outs.append((out / "road.fmu").read_bytes())
    assert len(outs[0]) > 1000
    assert outs[0] == outs[1], "two packagings of the same sources differ"


def test_harvesting_annotations_name_real_variables(dist_fmu: Path):
    """The unit's declared facts (docs/annotations.md), read with a plain XML
    parser: every effect parameter is a Real parameter of the unit with an
    increasing box (positive on a log scale); a box relative to another
    variable names a Real variable of the same unit; every switch is a
    Boolean parameter; every ledger variable is an energy in J; every mode
    switch is an Integer parameter whose min..max are its items' values 1..n,
    each named in its description."""
    import xml.etree.ElementTree as ET
    with zipfile.ZipFile(dist_fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    by_name = {}
    for sv in root.iter("ScalarVariable"):
        kind = next(c for c in sv if c.tag in ("Real", "Integer", "Boolean", "String", "Enumeration"))
        by_name[sv.get("name")] = (sv.get("causality", "local"), kind.tag, kind.get("unit"))
        assert kind.tag != "Enumeration", f"{sv.get('name')}: a mode switch is an Integer (docs/interfaces.md)"
    tools = [t for t in root.iter("Tool") if t.get("name") == "org.vehicle-harvesting"]
    # Every unit declares effects, a ledger or a mode switch (the controller: its mode).
    assert len(tools) == 1, dist_fmu.name
    for mode in tools[0].iter("Mode"):
        sv = next(v for v in root.iter("ScalarVariable") if v.get("name") == mode.get("variable"))
        integer = sv.find("Integer")
        values = [int(i.get("value")) for i in mode.iter("Item")]
        assert sv.get("causality") == "parameter" and integer is not None, mode.attrib
        assert values == list(range(1, len(values) + 1)), (mode.get("variable"), values)
        assert (int(integer.get("min")), int(integer.get("max"))) == (1, len(values)), mode.get("variable")
        for i in mode.iter("Item"):
            assert f"{i.get('value')} = {i.get('name')}" in sv.get("description"), (sv.get("description"), i.attrib)
    for tool in tools:
        for eff in tool.iter("Effect"):
            for p in eff.iter("Parameter"):
                causality, kind, unit = by_name[p.get("name")]
                assert (causality, kind) == ("parameter", "Real"), (eff.get("name"), p.attrib)
                lo, hi = float(p.get("min")), float(p.get("max"))
                assert lo < hi and (p.get("scale") == "linear" or lo > 0), p.attrib
                if p.get("relativeTo"):
                    _, rkind, runit = by_name[p.get("relativeTo")]
                    assert rkind == "Real" and runit == unit, (p.attrib, runit, unit)
            for s in eff.iter("Switch"):
                assert by_name[s.get("name")][:2] == ("parameter", "Boolean"), s.attrib
        for led in tool.iter("Ledger"):
            assert by_name[led.get("variable")][2] == "J", led.attrib


_README_ROW = re.compile(r"^\|\s*`?([A-Za-z_][A-Za-z0-9_]*)`?\s*\|\s*([-+]?[0-9][0-9.]*(?:e[-+]?[0-9]+)?)\s*\|")
_DOCS_ROW = re.compile(r"^\|\s*`([A-Za-z_][A-Za-z0-9_<>]*)`\s*\|[^|]*\|\s*([-+]?[0-9][0-9.]*(?:e[-+]?[0-9]+)?)\s*\|")
_DOCS_MODE_ROW = re.compile(r"^\|\s*`([A-Za-z_][A-Za-z0-9_]*)`\s*\|\s*mode\s*\|\s*`([A-Za-z_0-9]+)`\s*\|")
# The conventions' table of the framework's integrator tolerances, per unit.
_TOLERANCE_ROW = re.compile(r"^\|\s*`(\w+)`\s*\|[^|]*\|\s*([0-9.e+-]+)\s*\|\s*([0-9.e+-]+)\s*\|")


def _numeric_parameter_starts(fmu: Path) -> dict[str, float]:
    import xml.etree.ElementTree as ET
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    out = {}
    for sv in root.iter("ScalarVariable"):
        kind = next(c for c in sv if c.tag in ("Real", "Integer", "Boolean", "String", "Enumeration"))
        if sv.get("causality") == "parameter" and kind.tag in ("Real", "Integer") and kind.get("start") is not None:
            out[sv.get("name")] = float(kind.get("start"))
    return out


def test_documented_defaults_are_the_shipped_ones(dist_fmu: Path):
    """Every numeric parameter's start value in the packaged FMU is the
    default docs/interfaces.md gives in the unit's section (each must be
    there; full_vehicle's per-corner parameters as `name_<c>`, the
    integrator tolerances in the conventions' table; a mode switch's default
    by its item's name), and the one its
    README's tables give where they list it (to the digits printed: 1e-3
    relative). The controller's k2 was once 0 in the code and 2000 in its
    README."""
    starts = _numeric_parameter_starts(dist_fmu)
    text = (REPO_ROOT / "docs" / "interfaces.md").read_text()
    section = next(s for s in text.split("\n### ") if s.startswith(f"{dist_fmu.stem}:")).split("\n## ")[0]
    documented = {m.group(1): float(m.group(2)) for line in section.splitlines() if (m := _DOCS_ROW.match(line))}
    # A mode switch's row gives its default item by name (unit column "mode").
    from modes import all_modes

    modes = all_modes(dist_fmu)
    for line in section.splitlines():
        if (m := _DOCS_MODE_ROW.match(line)) and m.group(1) in modes:
            items = modes[m.group(1)]
            assert m.group(2) in items, f"{m.group(1)}: docs/interfaces.md's default '{m.group(2)}' is no item of {list(items)}"
            documented[m.group(1)] = float(items[m.group(2)])
    for line in text.splitlines():
        if (m := _TOLERANCE_ROW.match(line)) and m.group(1) == dist_fmu.stem:
            documented.update(rel_tol=float(m.group(2)), abs_tol=float(m.group(3)))
    for name in list(starts):
        corner = re.sub(r"_(fl|fr|rl|rr)$", "_<c>", name)
        if corner != name and corner in documented:
            documented[name] = documented[corner]
    readme = (REPO_ROOT / "fmus" / dist_fmu.stem / "README.md").read_text()
    listed = {m.group(1): float(m.group(2)) for line in readme.splitlines() if (m := _README_ROW.match(line))}
    wrong = []
    for name, start in starts.items():
        if name not in documented:
            wrong.append(f"{name}: not in docs/interfaces.md")
        for where, table in (("docs/interfaces.md", documented), ("README.md", listed)):
            if name in table and abs(table[name] - start) > 1e-3 * abs(start) + 1e-12:
                wrong.append(f"{name}: {where} says {table[name]:g}, the FMU starts at {start:g}")
    assert not wrong, f"{dist_fmu.name}: " + "; ".join(wrong)


# The ME-only section of fmi2Functions.h (a Co-Simulation FMU need not export these).
_ME_ONLY = {
    "fmi2EnterEventMode", "fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode", "fmi2CompletedIntegratorStep",
    "fmi2SetTime", "fmi2SetContinuousStates", "fmi2GetDerivatives", "fmi2GetEventIndicators",
    "fmi2GetContinuousStates", "fmi2GetNominalsOfContinuousStates",
}


def _fmi2_cs_functions() -> set[str]:
    """Every FMI 2.0 common and Co-Simulation function, from the standard's
    header as fmpy ships it (fmpy/c-code/fmi2Functions.h)."""
    import fmpy
    header = (Path(fmpy.__file__).parent / "c-code" / "fmi2Functions.h").read_text()
    names = set(re.findall(r"#define\s+(fmi2\w+)\s+fmi2FullName\(", header))
    assert len(names) == 44, f"fmi2Functions.h defines {len(names)} functions, the standard 44"
    return names - _ME_ONLY


def test_win64_dll_exports_every_fmi2_function(dist_fmu: Path):
    """binaries/win64/<id>.dll beside linux64: an x86-64 PE DLL whose export
    table (read with pefile, not with the harness's reader) names every FMI
    2.0 common and Co-Simulation function of the standard's header; and the
    harness's `validate` reports the same DLL as complete."""
    import pefile
    identifier = model_description(dist_fmu).coSimulation.modelIdentifier
    with zipfile.ZipFile(dist_fmu) as z:
        dll = z.read(f"binaries/win64/{identifier}.dll")
    pe = pefile.PE(data=dll, fast_load=True)
    pe.parse_data_directories(directories=[pefile.DIRECTORY_ENTRY["IMAGE_DIRECTORY_ENTRY_EXPORT"]])
    assert pe.FILE_HEADER.Machine == pefile.MACHINE_TYPE["IMAGE_FILE_MACHINE_AMD64"]
    assert pe.is_dll()
    exported = {s.name.decode() for s in pe.DIRECTORY_ENTRY_EXPORT.symbols if s.name}
    wanted = _fmi2_cs_functions()
    assert len(wanted) == 34
    assert wanted <= exported, f"{dist_fmu.name}: win64 DLL lacks {sorted(wanted - exported)}"
    proc = subprocess.run([str(HARNESS), "validate", str(dist_fmu)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert f"binaries/win64/{identifier}.dll exports all 34 FMI 2.0 Co-Simulation functions" in proc.stdout
    # The same run reads the aarch64 library's ELF export table, and takes its folder's name.
    assert f"binaries/aarch64-linux/{identifier}.so exports all 34 FMI 2.0 Co-Simulation functions" in proc.stdout
    assert "binaries/aarch64-linux is not" not in proc.stdout


def test_aarch64_library_is_an_aarch64_shared_object(dist_fmu: Path):
    """binaries/aarch64-linux/<id>.so (the FMI 3.0 platform tuple, which FMI
    2.0.4 prescribes for platforms other than x86): its ELF header, read here
    byte by byte, says a 64-bit little-endian shared object for AArch64
    (test_win64_dll_exports_every_fmi2_function has `validate` read its
    export table; tests/test_cross_binaries.py steps it under qemu-aarch64)."""
    identifier = model_description(dist_fmu).coSimulation.modelIdentifier
    with zipfile.ZipFile(dist_fmu) as z:
        elf = z.read(f"binaries/aarch64-linux/{identifier}.so")
    assert elf[:4] == b"\x7fELF", f"{dist_fmu.name}: binaries/aarch64-linux/{identifier}.so is not an ELF file"
    assert (elf[4], elf[5]) == (2, 1), "ELFCLASS64, little-endian"
    e_type, e_machine = struct.unpack_from("<HH", elf, 16)
    assert (e_type, e_machine) == (3, 183), (
        f"{dist_fmu.name}: e_type {e_type}, e_machine {e_machine} (want ET_DYN 3, EM_AARCH64 183)"
    )
