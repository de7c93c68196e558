"""Benchmark: the same scenario stepped by the harness, by a Python master
over fmpy (tests/pymaster.py, the same Jacobi algorithm), by libcosim
(libcosimpy) and by the harness's in-process reference, at equal
communication steps. Only the stepping loops are timed (loading and
initialization are not). Prints the times and the ratios, then per scenario
a sampled profile of `harness run --algorithm jacobi` (perf record, when perf
is installed: Debian's linux-perf): the share of the samples in each FMU's
binary, in the harness, and in the shared libraries and the kernel (libm's
sin/cos, libc's malloc and memmove are counted there, whoever called them).

    python scripts/bench.py [--scenario NAME ...] [--stop SECONDS]
"""

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from pymaster import python_jacobi  # noqa: E402

HARNESS = ROOT / "target" / "release" / "harness"
NS = 1_000_000_000


# The in-process reference integrates the whole vehicle as one stiff ODE: on
# full_vehicle_stack it takes minutes per 0.05 s, so it gets this long.
REFERENCE_TIMEOUT = 120


def harness_seconds(scenario, stop, extra, timeout=None):
    """(wall seconds of the stepping loop, order, steps); None for the time
    when the run took longer than `timeout`."""
    with tempfile.TemporaryDirectory() as out:
        try:
            subprocess.run([str(HARNESS), "run", str(scenario), "--algorithm", "jacobi", "--stop", str(stop), "--out", out, *extra],
                           check=True, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return None, None, None
        s = json.loads((Path(out) / "summary.json").read_text())
        return s["wall_seconds"], s["order"], s["steps"]


def calculated_value(fmu_path, parameters, name):
    """A calculated parameter, read from the FMU in initialization mode (fmpy)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(fmu_path))
    d = extract(str(fmu_path))
    f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="probe")
    f.instantiate()
    vars_ = {v.name: v for v in md.modelVariables}
    for k, v in parameters.items():
        var = vars_[k]
        if var.type == "Real":
            f.setReal([var.valueReference], [float(v)])
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    value = f.getReal([vars_[name].valueReference])[0]
    f.exitInitializationMode()  # fmi2Terminate is not allowed in initialization mode
    f.terminate()
    f.freeInstance()
    return value


def libcosim_seconds(scenario, stop, step):
    """The scenario in libcosim; None (with the reason) where libcosim cannot set it up."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave
    log_output_level(CosimLogLevel.ERROR)
    spec = tomllib.loads(scenario.read_text())
    base = scenario.parent
    ex = CosimExecution.from_step_size(round(step * NS))
    index, variables = {}, {}
    copies = tempfile.mkdtemp()
    for name, inst in sorted(spec["instances"].items()):
        fmu = (base / inst["fmu"]).resolve()
        # libcosimpy 0.0.6 cannot set FMI 2.0 enumerations: give it a
        # calibrated copy of the FMU that starts at the scenario's items.
        from fmpy import read_model_description
        md = read_model_description(str(fmu))
        enums = [f"{k}={v}" for k, v in inst.get("parameters", {}).items()
                 if any(x.name == k and x.type == "Enumeration" for x in md.modelVariables)]
        if enums:
            copy = Path(copies) / f"{name}.fmu"
            subprocess.run([str(HARNESS), "repack", str(fmu), *sum((["--set", e] for e in enums), []), "--out", str(copy)],
                           check=True, capture_output=True, text=True)
            fmu = copy
        i = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name=name))
        index[name] = i
        variables[name] = {v.name.decode(): v for v in ex.slave_variables(i)}
    for name, inst in spec["instances"].items():
        for var, value in inst.get("parameters", {}).items():
            if var not in variables[name]:
                continue  # an enumeration: carried by the calibrated copy (see below)
            v = variables[name][var]
            if isinstance(value, bool):
                ex.boolean_initial_value(index[name], v.reference, value)
            elif isinstance(value, int) and v.type == 1:
                ex.integer_initial_value(index[name], v.reference, value)
            elif isinstance(value, str):
                ex.string_initial_value(index[name], v.reference, value)
            else:
                ex.real_initial_value(index[name], v.reference, float(value))
    for text in spec.get("parameter_connections", []):
        a, b = [s.strip() for s in text.split("->")]
        (fi, fv), (ti, tv) = a.split(".", 1), b.split(".", 1)
        value = calculated_value((base / spec["instances"][fi]["fmu"]).resolve(), spec["instances"][fi].get("parameters", {}), fv)
        ex.real_initial_value(index[ti], variables[ti][tv].reference, value)
    for text in spec.get("connections", []):
        a, b = [s.strip() for s in text.split("->")]
        (fi, fv), (ti, tv) = a.split(".", 1), b.split(".", 1)
        va, vb = variables[fi][fv], variables[ti][tv]
        connect = {0: ex.connect_real_variables, 1: ex.connect_integer_variables, 3: ex.connect_boolean_variables}[va.type]
        connect(index[fi], va.reference, index[ti], vb.reference)
    n = round(stop / step)
    started = time.perf_counter()
    if not ex.step(n):
        return None, "libcosim failed a step"
    return time.perf_counter() - started, ""


def profile_summary(scenario, stop):
    """Shares of perf's samples per binary (dso) over a whole `harness run`."""
    if shutil.which("perf") is None:
        return "  profile: perf not found (apt-get install linux-perf)"
    with tempfile.TemporaryDirectory() as d:
        data = Path(d) / "perf.data"
        rec = subprocess.run(["perf", "record", "-q", "-F", "999", "-o", str(data), "--", str(HARNESS), "run", str(scenario),
                              "--algorithm", "jacobi", "--stop", str(stop), "--out", str(Path(d) / "out")],
                             capture_output=True, text=True)
        if rec.returncode != 0:
            return f"  profile: perf record failed: {rec.stderr.strip()[-300:]}"
        rep = subprocess.run(["perf", "report", "-i", str(data), "--stdio", "--sort", "dso"], capture_output=True, text=True)
    shares = [(float(m.group(1)), m.group(2)) for m in re.finditer(r"^\s*([0-9.]+)%\s+(\S+)", rep.stdout, re.M)]
    if not shares:
        return "  profile: perf report gave no samples"
    named = []
    for share, dso in shares[:9]:
        what = ("master" if dso == "harness" else "FMU " + dso.removesuffix(".so") if dso.endswith(".so") and not dso.startswith("lib")
                else dso)
        named.append(f"{what} {share:.0f} %")
    return "  profile (perf, whole run): " + ", ".join(named)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", nargs="*", default=["speed_bump", "road_30kmh", "seat_regenerative", "full_vehicle_stack"])
    ap.add_argument("--stop", type=float, default=1.0)
    args = ap.parse_args()
    profiles = []
    print(f"{'scenario':<18} {'steps':>7} {'harness':>10} {'reference':>10} {'fmpy':>10} {'libcosim':>10}   "
          f"{'fmpy/harness':>12} {'libcosim/harness':>16} {'harness/reference':>17}")
    for name in args.scenario:
        scenario = ROOT / "scenarios" / f"{name}.toml"
        step = tomllib.loads(scenario.read_text())["experiment"]["step"]
        t_h, order, steps = harness_seconds(scenario, args.stop, [])
        t_ref, _, _ = harness_seconds(scenario, args.stop, ["--reference"], timeout=REFERENCE_TIMEOUT)
        timing = {}
        python_jacobi(scenario, args.stop, step, order, timing)
        t_py = timing["loop"]
        t_lc, why = libcosim_seconds(scenario, args.stop, step)
        lc = f"{t_lc:10.3f}" if t_lc is not None else f"{'n/a':>10}"
        lc_ratio = f"{t_lc / t_h:16.1f}" if t_lc is not None else f"{'n/a':>16}"
        profiles.append(f"{name}:\n" + profile_summary(scenario, args.stop))
        ref = f"{t_ref:10.3f}" if t_ref is not None else f"{'>' + str(REFERENCE_TIMEOUT):>10}"
        ref_ratio = f"{t_h / t_ref:17.2f}" if t_ref is not None else f"{'n/a':>17}"
        print(f"{name:<18} {steps:>7} {t_h:10.3f} {ref} {t_py:10.3f} {lc}   {t_py / t_h:12.1f} {lc_ratio} {ref_ratio}")
        if why:
            print(f"  libcosim: {why}")
    print("times in seconds of the stepping loop; ratios above 1 mean the harness is faster (last column: how many times the reference's time the harness takes)")
    print("\n".join(profiles))


if __name__ == "__main__":
    main()
