"""Benchmark of the measured-data loop: how long `harness diagnose` takes on a
10 s record with the full vocabulary of effects, on 2 worker threads (and on
1, for the speed-up).

No single physical scenario holds every unit of the vocabulary, so two 10 s
records cover it together:

- road_30kmh (road -> suspension + piezo_beam + power_electronics): the wheel,
  beam and circuit effects; the record has strut friction in it;
- seat_regenerative, cut to 10 s (seat + bldc_actuator + controller): the seat
  and actuator effects; the record has cogging torque in it (the scenario
  already declares the seat's friction).

Each record is made by scripts/make_record.py's make_record: `harness run`
with the effect switched on (--set), the driving column (road.y) and the
measured channels kept (every n-th communication point), and seeded Gaussian
noise of 2 % of each measured channel's standard deviation. The loop is not
told which effect is in the data. Per record it prints the wall time of the
diagnosis with --threads 2 and --threads 1, the simulations the loop ran, the
time of one plain `harness run` of the same scenario (the diagnosis in units
of one simulation), the verdict and the selected effect; then a table.

    python scripts/bench_diagnose.py [--quick] [--out DIR] [--harness BINARY]

Then a real record's case, on 2 threads: the 64 s shaker record of the
lumped beam at 64 Hz (tests/test_real_records.py's harvester_record and
beam_scenario: tests/truth.py's linear harvester sampled by its DAQ, 2 %
noise, reversed polarity, a 0.3 V offset), diagnosed from the far-off
nominal values of test_far_off_parameters_are_calibrated_and_the_polarity_found
(five parameters 2-50 times off, in their boxes): a diagnosis that is
nearly all calibration. The aim is 30 s on 2 cores.

--quick cuts the records to 2 s, and the real record to 8 s (a smoke run of
the script, not a benchmark).
The harness binary is copied first, so that a rebuild during the run cannot
mix two versions. Times are wall-clock and only as quiet as the machine.
"""

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path


ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))
from make_record import make_record  # noqa: E402
HARNESS = ROOT / "target" / "release" / "harness"  # replaced by a copy in main()

# The two records. `every`: keep every n-th communication point (1 kHz here).
CASES = [
    {
        "name": "road_30kmh",
        "scenario": ROOT / "scenarios" / "road_30kmh.toml",
        "set": ["suspension.f_coulomb=150"],
        "drive": ["road.y"],
        "measure": ["suspension.z_s", "suspension.z_u", "piezo_beam.w_tip", "power_electronics.v_p"],
        "every": 10,
    },
    {
        "name": "seat_regenerative",
        "scenario": ROOT / "scenarios" / "seat_regenerative.toml",
        # 0.5 N m, about 5 % of the brake's torque, as the cogging test of
        # harness/cli/tests/diagnose.rs: at 0.05 N m the record was within the
        # noise floor as declared (verdict none, no simulation traced).
        "set": ["bldc_actuator.t_cog=0.5"],
        "drive": ["road.y"],
        "measure": ["seat.a1", "seat.travel", "bldc_actuator.f_act"],
        "every": 8,  # 1.25e-4 s steps: 1 kHz
    },
]


def scenario_for(case, stop, out):
    """The scenario file to diagnose at this record length: the bundled one
    when its experiment already spans [0, stop], else a copy (FMU paths made
    absolute) whose experiment stops at `stop`, since a record must cover the
    scenario's whole experiment."""
    src = case["scenario"]
    spec = tomllib.loads(src.read_text())
    e = spec["experiment"]
    if e.get("start", 0.0) == 0.0 and abs(e["stop"] - stop) < 1e-12:
        return src
    text = src.read_text()
    for inst in spec["instances"].values():
        fmu = inst["fmu"]
        text = text.replace(f'"{fmu}"', json.dumps(str((src.parent / fmu).resolve())))
    head, sep, rest = text.partition("[experiment]")
    rest, n = re.subn(r"(?m)^stop\s*=\s*[^\n#]+", f"stop = {stop!r}", rest, count=1)
    assert sep and n == 1, f"{src}: no stop in [experiment]"
    path = out / f"{case['name']}_{stop:g}s.toml"
    path.write_text(head + sep + rest)
    assert tomllib.loads(path.read_text())["experiment"]["stop"] == stop
    return path


def harness(*args):
    """Runs the harness; returns (seconds, completed process)."""
    started = time.perf_counter()
    p = subprocess.run([str(HARNESS), *map(str, args)], capture_output=True, text=True)
    return time.perf_counter() - started, p


def record_of(case, stop, noise, seed, path):
    try:
        return make_record(case["scenario"], case["set"], stop, noise, case["drive"], case["measure"], path, seed=seed, every=case["every"], harness=HARNESS)
    except subprocess.CalledProcessError as e:
        sys.exit(f"bench_diagnose: generating the {case['name']} record failed:\n{e.stderr}")


def plain_run(scenario, out):
    """One plain `harness run`: the process's wall time and its stepping loop's."""
    seconds, p = harness("run", scenario, "--out", out)
    if p.returncode != 0:
        sys.exit(f"bench_diagnose: harness run {scenario} failed:\n{p.stderr}")
    return seconds, json.loads((Path(out) / "summary.json").read_text())["wall_seconds"]


def diagnose(scenario, record, out, threads):
    seconds, p = harness("diagnose", scenario, "--measured", record, "--out", out, "--threads", threads)
    report = out / "report.json"
    if p.returncode != 0 or not report.is_file():
        print(f"  diagnose --threads {threads} FAILED (exit {p.returncode}):\n{p.stderr}")
        return seconds, None
    return seconds, json.loads(report.read_text())


def simulations(r):
    n = sum(c["simulations"] for c in r["candidates"])
    if r.get("parameters_fit"):
        n += r["parameters_fit"]["simulations"]
    return n


def selected(r):
    if r is None:
        return "-"
    return "; ".join(f"{s['effect']} on {s['instance']} " + ", ".join(f"{k}={v:.4g}" for k, v in s["parameters"].items()) for s in r["selected"]) or "-"


def where_the_time_went(r):
    """The report's timing: each stage's seconds and simulations, and the
    candidates that took longest (their simulations, their seconds on a
    worker thread)."""
    t = r["timing"]
    stages = "; ".join(f"{st['stage']} {st['seconds']:.1f} s" + (f" ({st['simulations']} simulations)" if st["simulations"] is not None else "")
                       for st in t["stages"])
    print(f"  --threads 2, where the time went: {stages}; one run as declared {t['one_run_seconds']:.2f} s")
    worst = sorted(r["candidates"], key=lambda c: -c["seconds"])[:5]
    print("  longest candidates: " + "; ".join(f"{c['effect']} on {c['instance']} {c['simulations']} simulations {c['seconds']:.1f} s" for c in worst))


def real_record(out, duration):
    """The 64 s shaker record, diagnosed from far-off values on 2 threads:
    (seconds, report or None)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from test_real_records import LUMPED_NOMINAL, LUMPED_TRUE, beam_scenario, harvester_record  # noqa: E402

    record = out / f"shaker_{duration:g}s_record.csv"
    harvester_record(record, seed=4, duration=duration)
    scenario = beam_scenario(out / f"shaker_{duration:g}s.toml", LUMPED_NOMINAL, duration, uncertain=True)
    print(f"\nshaker record, {duration:g} s at 64 Hz ({record}), five parameters 2-50 times off")
    seconds, r = diagnose(scenario, record, out / "shaker_threads2", 2)
    if r is not None:
        cal = r["calibration"]
        off = max(abs(cal["parameters"][f"piezo_beam.{k}"] / v - 1) for k, v in LUMPED_TRUE.items())
        print(f"  diagnose --threads 2: {seconds:.1f} s (aim 30 s), {simulations(r)} simulations, verdict {r['verdict']}; "
              f"calibration {cal['simulations']} simulations ({cal['starts']} starts, {cal['local_searches']} local searches), "
              f"parameters within {100 * off:.2f} % of the truth; held-out error {r['error_before']['held_out']:.4f} -> "
              f"{r['error_after']['held_out']:.4f} (floor {r['noise_floor_held_out']:.4f})")
        where_the_time_went(r)
    return seconds, r


def main():
    global HARNESS
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 s records instead of 10 s (a smoke run)")
    ap.add_argument("--noise", type=float, default=0.02, help="noise RMS as a fraction of each measured channel's std")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "bench_diagnose")
    ap.add_argument("--harness", type=Path, default=HARNESS, help="the harness binary (default target/release/harness)")
    a = ap.parse_args()
    stop = 2.0 if a.quick else 10.0
    a.out.mkdir(parents=True, exist_ok=True)
    out = a.out.resolve()
    HARNESS = out / "harness"
    shutil.copy2(a.harness, HARNESS)
    print(f"harness diagnose ({a.harness}) on {stop:g} s records, {a.noise:.0%} noise, seed {a.seed}; {os.cpu_count()} CPUs; out {out}")
    rows = []
    for case in CASES:
        name = case["name"]
        print(f"\n{name}: effect in the record {' '.join(case['set'])}")
        scenario = scenario_for(case, stop, out)
        record = out / f"{name}_record.csv"
        n = record_of(case, stop, a.noise, a.seed, record)
        print(f"  record {record}: {n} samples, drive {', '.join(case['drive'])}, measured {', '.join(case['measure'])}")
        with tempfile.TemporaryDirectory() as tmp:
            run_s, loop_s = plain_run(scenario, tmp)
        print(f"  one plain harness run: {run_s:.2f} s (stepping loop {loop_s:.2f} s)")
        t, rep = {}, {}
        for threads in (2, 1):
            t[threads], rep[threads] = diagnose(scenario, record, out / f"{name}_threads{threads}", threads)
            r = rep[threads]
            if r is not None:
                print(f"  diagnose --threads {threads}: {t[threads]:.1f} s, {simulations(r)} simulations, "
                      f"verdict {r['verdict']}, selected {selected(r)}; error {r['error_before']['total']:.4f} -> {r['error_after']['total']:.4f} "
                      f"(held-out {r['error_before']['held_out']:.4f} -> {r['error_after']['held_out']:.4f}, noise floor {r['noise_floor_held_out']:.4f})")
        if rep[2] is not None:
            where_the_time_went(rep[2])
        r2, r1 = rep[2], rep[1]
        if r2 is not None and r1 is not None and (r2["verdict"], r2["selected"]) != (r1["verdict"], r1["selected"]):
            print("  NOTE: --threads 1 and --threads 2 disagree:", selected(r1), "vs", selected(r2))
        if r2 is not None and r2["verdict"] != "effect":
            print(f"  NOTE: verdict {r2['verdict']}, not effect; report {out / f'{name}_threads2' / 'report.md'}")
        rows.append((name, case["set"], t, rep, run_s, loop_s))

    print(f"\n{'record':<18} {'effect in record':<26} {'diag 2 thr':>10} {'diag 1 thr':>10} {'1->2':>5} {'sims':>5} "
          f"{'one run':>8} {'diag/run':>8}  {'verdict':<11} selected (--threads 2)")
    for name, sets, t, rep, run_s, loop_s in rows:
        r = rep[2]
        sims = simulations(r) if r else 0
        speedup = f"{t[1] / t[2]:5.2f}" if rep[1] and rep[2] else f"{'-':>5}"
        print(f"{name:<18} {' '.join(sets):<26} {t[2]:10.1f} {t[1]:10.1f} {speedup} {sims:>5} "
              f"{run_s:8.2f} {t[2] / run_s:8.1f}  {(r or {}).get('verdict', 'FAILED'):<11} {selected(r)}")
    total2 = sum(r[2][2] for r in rows)
    total1 = sum(r[2][1] for r in rows)
    print(f"{'both (full vocab.)':<18} {'':<26} {total2:10.1f} {total1:10.1f} {total1 / total2:5.2f}")
    print("wall times in seconds (diagnose: the whole command; one run: a plain `harness run` of the scenario diagnosed, "
          "as a process); sims: candidates' simulations plus the uncertain parameters' fit, from report.json; "
          "diag/run: the 2-thread diagnosis in units of one run")
    real_record(out, 8.0 if a.quick else 64.0)


if __name__ == "__main__":
    main()
