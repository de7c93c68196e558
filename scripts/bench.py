"""Benchmark: the same scenario stepped by the harness, by a Python master
over fmpy (tests/pymaster.py, the same Jacobi algorithm), by libcosim
(libcosimpy; mode switches set as Integers by their items' values) and by the
harness's in-process reference, at equal communication steps. Only the
stepping loops are timed (loading and initialization are not; the harness's
time includes writing results.csv to its last row). The harness, fmpy and
libcosim run --repeat times each, in turns, and the medians are compared (a
host that slows one run slows the others' turns too); the reference runs
once. Prints the times and the
ratios, how close libcosim's last values come to fmpy's (the same model set
up alike), then per scenario a sampled profile of `harness run --algorithm
jacobi` (perf record, when perf is installed: Debian's linux-perf): the
share of the stepping loop's samples in each FMU's binary, in the harness
(the master), in the shared libraries and the kernel (libm's sin/cos and
libc's memmove are counted there, whoever called them), and in the thread
that writes results.csv.

    python scripts/bench.py [--scenario NAME ...] [--stop SECONDS] [--repeat N]
"""

import argparse
import json
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from modes import mode_items  # noqa: E402
from pymaster import python_jacobi  # noqa: E402

HARNESS = ROOT / "target" / "release" / "harness"
NS = 1_000_000_000


# The in-process reference integrates the whole scenario as one ODE at the
# units' tolerances (full_vehicle_stack: 0.16 s for 1 s on the shared
# machine, docs/performance.md); a run past this is reported as n/a.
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
    try:
        f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="probe")
        f.instantiate()
        vars_ = {v.name: v for v in md.modelVariables}
        for k, v in parameters.items():
            var = vars_[k]
            if var.type == "Real":
                f.setReal([var.valueReference], [float(v)])
            elif var.type == "Integer":
                # A mode switch by its item's name, or a number.
                f.setInteger([var.valueReference], [mode_items(fmu_path, k)[v] if isinstance(v, str) else int(v)])
            elif var.type == "Boolean":
                f.setBoolean([var.valueReference], [bool(v)])
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        value = f.getReal([vars_[name].valueReference])[0]
        f.exitInitializationMode()  # fmi2Terminate is not allowed in initialization mode
        f.terminate()
        f.freeInstance()
        return value
    finally:
        shutil.rmtree(d, ignore_errors=True)


def libcosim_seconds(scenario, stop, step, columns=None):
    """The scenario in libcosim: (seconds of the stepping loop, why not, and
    with `columns` the last values of those that are Real); None for the
    time where libcosim failed. libcosim steps with its fixed-step algorithm
    (Jacobi, inputs held over the step) and records nothing: the observer
    that reads the last values (it copies every variable at every step) is
    there only with `columns`."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    log_output_level(CosimLogLevel.ERROR)
    spec = tomllib.loads(scenario.read_text())
    base = scenario.parent
    ex = CosimExecution.from_step_size(round(step * NS))
    index, variables, paths = {}, {}, {}
    for name, inst in sorted(spec["instances"].items()):
        paths[name] = (base / inst["fmu"]).resolve()
        index[name] = ex.add_local_slave(CosimLocalSlave(fmu_path=str(paths[name]), instance_name=name))
        variables[name] = {v.name.decode(): v for v in ex.slave_variables(index[name])}
    for name, inst in spec["instances"].items():
        for var, value in inst.get("parameters", {}).items():
            v = variables[name][var]
            if isinstance(value, str) and v.type == 1:
                # A mode switch (an Integer) by its item's name.
                value = mode_items(paths[name], var)[value]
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
    if columns:
        observer = CosimObserver.create_last_value()
        ex.add_observer(observer)
    n = round(stop / step)
    started = time.perf_counter()
    if not ex.step(n):
        return None, "libcosim failed a step", {}
    seconds = time.perf_counter() - started
    last = {}
    for column in columns or []:
        i, var = column.split(".", 1)
        v = variables[i][var]
        if v.type == 0:
            last[column] = observer.last_real_values(index[i], [v.reference])[0]
    return seconds, "", last


FMU_LIBRARY = re.compile(r"(/\S*?)/binaries/linux64/(\w+)\.so")


def restore_fmu_libraries(perf_data, scenario):
    """Puts each FMU's library back where the run had extracted it (the
    harness removes its extraction folders on exit; perf needs the files to
    unwind through them). Returns the folders to remove afterwards."""
    mmaps = subprocess.run(["perf", "script", "-i", str(perf_data), "--show-mmap-events", "-F", "comm"],
                           capture_output=True, text=True).stdout
    spec = tomllib.loads(scenario.read_text())
    fmus = {inst["fmu"] for inst in spec["instances"].values()}
    folders = set()
    for folder, name in set(FMU_LIBRARY.findall(mmaps)):
        member = f"binaries/linux64/{name}.so"
        for fmu in fmus:
            with zipfile.ZipFile(scenario.parent / fmu) as z:
                if member in z.namelist():
                    z.extract(member, folder)
                    folders.add(folder)
                    break
    return folders


# The profiled run is at least this many steps long (4,000 samples a second).
PROFILE_STEPS = 5000


def profile_summary(scenario, stop):
    """Where the stepping loop's time goes: perf's samples of `harness run
    --algorithm jacobi` (call chains by DWARF unwinding), at least
    PROFILE_STEPS steps long, in Master::run_observed
    and in the results writer thread, by the binary that was running: each
    FMU, the master (the harness binary), the shared libraries and the
    kernel (libm's sin/cos and libc's memmove are counted there, whoever
    called them)."""
    if shutil.which("perf") is None:
        return "  profile: perf not found (apt-get install linux-perf)"
    stop = max(stop, PROFILE_STEPS * tomllib.loads(scenario.read_text())["experiment"]["step"])
    with tempfile.TemporaryDirectory() as d:
        data = Path(d) / "perf.data"
        rec = subprocess.run(["perf", "record", "-q", "-F", "4000", "--call-graph", "dwarf,16384", "-o", str(data), "--",
                              str(HARNESS), "run", str(scenario), "--algorithm", "jacobi", "--stop", str(stop),
                              "--out", str(Path(d) / "out")],
                             capture_output=True, text=True)
        if rec.returncode != 0:
            return f"  profile: perf record failed: {rec.stderr.strip()[-300:]}"
        folders = restore_fmu_libraries(data, scenario)
        try:
            script = subprocess.run(["perf", "script", "--no-inline", "-i", str(data), "-F", "comm,ip,sym,dso"],
                                    capture_output=True, text=True).stdout
        finally:
            for folder in folders:
                shutil.rmtree(folder, ignore_errors=True)
    shares, outside, total = {}, 0, 0
    for sample in script.split("\n\n"):
        lines = [x for x in sample.strip().split("\n") if x.strip()]
        if len(lines) < 2:
            continue
        total += 1
        comm = lines[0].split()[0]
        frames = lines[1:]
        leaf = re.search(r"\(([^()]*)\)\s*$", frames[0])
        dso = Path(leaf.group(1)).name if leaf else "?"
        if comm == "results":
            what = "results writer"
        elif any("::run_observed" in f for f in frames):
            what = ("master" if dso == "harness" else "kernel" if dso == "[kernel.kallsyms]"
                    else f"FMU {dso.removesuffix('.so')}" if FMU_LIBRARY.search(frames[0]) else dso)
        else:
            outside += 1
            continue
        shares[what] = shares.get(what, 0) + 1
    looped = total - outside
    if looped == 0:
        return "  profile: perf gave no samples in the stepping loop"
    named = ", ".join(f"{what} {100 * n / looped:.0f} %" for what, n in sorted(shares.items(), key=lambda x: -x[1])
                      if 100 * n / looped >= 0.5)
    return (f"  profile (perf, run to {stop:g} s: {looped} samples in the stepping loop and the results writer, "
            f"{100 * outside / total:.0f} % of the run's samples outside them): {named}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", nargs="*", default=["speed_bump", "road_30kmh", "seat_regenerative", "full_vehicle_stack"])
    ap.add_argument("--stop", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=5, help="runs of the harness, fmpy and libcosim each, in turns (medians)")
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error(f"--repeat {args.repeat}: at least 1 run")
    profiles = []
    print(f"{'scenario':<18} {'steps':>7} {'harness':>10} {'reference':>10} {'fmpy':>10} {'libcosim':>10}   "
          f"{'fmpy/harness':>12} {'libcosim/harness':>16} {'reference/harness':>17}")
    for name in args.scenario:
        scenario = ROOT / "scenarios" / f"{name}.toml"
        step = tomllib.loads(scenario.read_text())["experiment"]["step"]
        t_ref, _, _ = harness_seconds(scenario, args.stop, ["--reference"], timeout=REFERENCE_TIMEOUT)
        runs = {"harness": [], "fmpy": [], "libcosim": []}
        for _ in range(args.repeat):
            t, order, steps = harness_seconds(scenario, args.stop, [])
            runs["harness"].append(t)
            timing = {}
            columns, _, rows = python_jacobi(scenario, args.stop, step, order, timing)
            runs["fmpy"].append(timing["loop"])
            t, why, _ = libcosim_seconds(scenario, args.stop, step)
            runs["libcosim"].append(t)  # None where libcosim cannot run it
        t_h, t_py = statistics.median(runs["harness"]), statistics.median(runs["fmpy"])
        lc_times = [t for t in runs["libcosim"] if t is not None]
        t_lc = statistics.median(lc_times) if lc_times else None
        _, _, last = libcosim_seconds(scenario, args.stop, step, columns)
        lc = f"{t_lc:10.3f}" if t_lc is not None else f"{'n/a':>10}"
        lc_ratio = f"{t_lc / t_h:16.1f}" if t_lc is not None else f"{'n/a':>16}"
        profiles.append(f"{name}:\n" + profile_summary(scenario, args.stop))
        ref = f"{t_ref:10.3f}" if t_ref is not None else f"{'>' + str(REFERENCE_TIMEOUT):>10}"
        ref_ratio = f"{t_ref / t_h:17.1f}" if t_ref is not None else f"{'n/a':>17}"
        print(f"{name:<18} {steps:>7} {t_h:10.3f} {ref} {t_py:10.3f} {lc}   {t_py / t_h:12.1f} {lc_ratio} {ref_ratio}")
        if args.repeat > 1:
            ran = {k: [t for t in v if t is not None] for k, v in runs.items()}
            spread = ", ".join(f"{k} {min(v):.3f}-{max(v):.3f}" for k, v in ran.items() if v)
            pairs = [lc / h for h, lc in zip(runs["harness"], runs["libcosim"]) if lc is not None]
            turns = f"; libcosim/harness turn by turn {min(pairs):.1f}-{max(pairs):.1f}" if pairs else ""
            print(f"  {args.repeat} runs each: {spread} s{turns}")
        if why:
            print(f"  libcosim: {why}")
        elif last:
            # The same model? libcosim holds inputs over a step where the
            # others extrapolate them: close, not equal.
            # A signal constant in fmpy's run has no range to compare against:
            # its two last values are printed instead.
            ranges = rows.max(axis=0) - rows.min(axis=0)
            moving = {c: v for c, v in last.items() if ranges[columns.index(c)] > 0}
            diff = {c: abs(v - rows[-1, columns.index(c)]) / ranges[columns.index(c)] for c, v in moving.items()}
            if diff:
                worst = max(diff, key=diff.get)
                print(f"  libcosim's last values against fmpy's: at most {100 * diff[worst]:.2g} % of the signal's range ({worst})")
            flat = [f"{c} fmpy {rows[-1, columns.index(c)]:.3g}, libcosim {v:.3g}" for c, v in last.items()
                    if c not in moving and v != rows[-1, columns.index(c)]]
            if flat:
                print(f"  constant in fmpy's run, not in libcosim's: {'; '.join(flat)}")
    print(f"times in seconds of the stepping loop, medians of {args.repeat} runs (the reference: one); ratios above 1 mean the harness is faster (last column: how many times the co-simulation's time the reference takes; the aim is 10 or less)")
    print("\n".join(profiles))


if __name__ == "__main__":
    main()
