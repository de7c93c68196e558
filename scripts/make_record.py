"""Makes a 'measured' record for the measured-data loop: runs a scenario with
an effect switched on (harness --set), keeps the driving column(s) and the
measured channels, and adds seeded Gaussian noise at a known level (a fraction
of each measured channel's standard deviation). The loop is not told which
effect is in the data.

    python scripts/make_record.py --scenario S.toml --set inst.param=value --stop T \
        --noise 0.02 --drive road.y --measure seat.travel seat.a1 --out record.csv
"""

import argparse
import subprocess
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
HARNESS = ROOT / "target" / "release" / "harness"


def make_record(scenario, sets, stop, noise, drive, measure, out, seed=7, every=1, harness=HARNESS):
    """Writes the record `out`; returns its number of samples. Every `every`-th
    communication point is kept. Raises CalledProcessError (with the
    harness's stderr) when the run fails."""
    columns = drive + measure
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [str(harness), "run", str(scenario), "--stop", str(stop), "--record", ",".join(columns), "--out", tmp]
        for s in sets:
            cmd += ["--set", s]
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        csv = Path(tmp) / "results.csv"
        # Header cells are the variables' names (their units are in results.units.csv).
        data = np.genfromtxt(csv, delimiter=",", names=True, deletechars="")
    data = data[::every]
    rng = np.random.default_rng(seed)
    cols = [data["time"]] + [data[c] for c in drive]
    for c in measure:
        y = data[c]
        cols.append(y + noise * np.std(y) * rng.standard_normal(len(y)))
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(out, np.column_stack(cols), delimiter=",", header=",".join(["time"] + columns), comments="", fmt="%.17g")
    return len(data)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--set", action="append", default=[], dest="sets")
    ap.add_argument("--stop", type=float, required=True)
    ap.add_argument("--noise", type=float, default=0.02, help="noise RMS as a fraction of each measured channel's std")
    ap.add_argument("--drive", nargs="*", default=["road.y"])
    ap.add_argument("--measure", nargs="*", default=["seat.travel", "seat.a1"])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    n = make_record(a.scenario, a.sets, a.stop, a.noise, a.drive, a.measure, a.out, seed=a.seed)
    print(f"record {a.out}: {n} samples, effect {' '.join(a.sets) or 'none'}, noise {a.noise:.1%} of each channel's std")


if __name__ == "__main__":
    main()
