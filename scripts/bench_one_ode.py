"""The one-ODE coupling (`harness run --algorithm one-ode`: every instance as
Model Exchange, their states integrated together by the master) against the
co-simulation of the same scenario (its own algorithm and step, the units'
Co-Simulation kind) and the in-process reference (`run --reference`: the
Rust models composed into one ODE without FMI).

For each scenario it runs the three, then prints, for the recorded columns,
the largest RMS and the largest maximum difference relative to each
column's range in the reference (naming the column), the figures of
summary.json side by side, and each run's wall time (summary.json's
`wall_seconds`: the stepping loop with results.csv written; loading and
initialization excluded). docs/standards.md ("One ODE across the FMI
boundary") holds the table this prints.

    python scripts/bench_one_ode.py [--scenario NAME ...] [--out DIR]
"""

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
HARNESS = ROOT / "target" / "release" / "harness"
DEFAULT = ["speed_bump", "speed_bump_storage", "seat_passive"]
RUNS = {"co-simulation": [], "one-ode": ["--algorithm", "one-ode"], "reference": ["--reference"]}


def read(out: Path) -> tuple[dict[str, np.ndarray], dict]:
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.reader(f))
    cols = {h: np.array([float(r[i]) for r in rows[1:]]) for i, h in enumerate(rows[0])}
    return cols, json.loads((out / "summary.json").read_text())


def run(scenario: Path, out: Path, extra: list[str]):
    p = subprocess.run([str(HARNESS), "run", str(scenario), "--out", str(out), *extra], capture_output=True, text=True)
    if p.returncode != 0:
        return None, p.stderr.strip().splitlines()[-1] if p.stderr.strip() else f"exit {p.returncode}"
    return read(out), None


def differences(a: dict, b: dict) -> tuple[tuple[float, str], tuple[float, str]]:
    """Largest RMS and largest max |a - b| over the common columns, relative to b's range."""
    rms, mx = (0.0, ""), (0.0, "")
    for name in a:
        if name == "time" or name not in b or len(a[name]) != len(b[name]):
            continue
        span = np.ptp(b[name])
        if span == 0:
            continue
        d = np.abs(a[name] - b[name]) / span
        rms = max(rms, (float(np.sqrt(np.mean(d**2))), name))
        mx = max(mx, (float(d.max()), name))
    return rms, mx


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", action="append", help="a bundled scenario's name (repeatable)")
    ap.add_argument("--out", default=str(ROOT / "out" / "bench_one_ode"), help="where the runs write")
    args = ap.parse_args()
    for name in args.scenario or DEFAULT:
        scenario = ROOT / "scenarios" / f"{name}.toml"
        results, errors = {}, {}
        for kind, extra in RUNS.items():
            results[kind], errors[kind] = run(scenario, Path(args.out) / name / kind, extra)
        print(f"== {name}")
        for kind in RUNS:
            if results[kind] is None:
                print(f"  {kind}: refused or failed: {errors[kind]}")
            else:
                print(f"  {kind}: {results[kind][1]['wall_seconds']:.3f} s wall")
        truth = "reference" if results["reference"] is not None else "one-ode"
        for kind in RUNS:
            if kind == truth or results[kind] is None or results[truth] is None:
                continue
            (rms, rn), (mx, mn) = differences(results[kind][0], results[truth][0])
            print(f"  {kind} vs {truth}: RMS {rms:.2e} of the range ({rn}), max {mx:.2e} ({mn})")
        if results["one-ode"] is not None and results["co-simulation"] is not None:
            (rms, rn), (mx, mn) = differences(results["one-ode"][0], results["co-simulation"][0])
            print(f"  one-ode vs co-simulation: RMS {rms:.2e} of the range ({rn}), max {mx:.2e} ({mn})")
        figures = {k: {f["name"]: f["value"] for f in r[1].get("figures", [])} for k, r in results.items() if r}
        for f in next(iter(figures.values()), {}):
            print("  figure %-40s " % f + "  ".join(f"{k} {v.get(f, float('nan')):.6g}" for k, v in figures.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
