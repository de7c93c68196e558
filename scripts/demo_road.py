"""Demo: the road unit's profiles, simulated through fmpy (FMI 2.0 Co-Simulation).

    .venv/bin/python scripts/demo_road.py [--fmu dist/road.fmu] [--out out/demo]

Prints a table of figures per profile and writes
out/demo/road_profiles.csv (profile, time, y, y_dot, y_ddot, distance) and
out/demo/road_profiles.png. Stands in for the harness until that exists.
"""

from __future__ import annotations

import argparse
import csv
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from fmpy import simulate_fmu  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
STEP = 1e-3  # communication step [s]

# profile -> (stop time [s], extra start values); everything else at its default.
PROFILES = {
    "bump": (1.0, {}),
    "iso8608": (5.0, {}),
    "harmonic": (1.0, {}),
    "chirp": (10.0, {}),
    "band_random": (10.0, {}),
}
OUTPUTS = ["y", "y_dot", "y_ddot", "distance"]


def profile_values(fmu: Path) -> dict[str, int]:
    """The items of the road's mode switch `profile` (an Integer; its items in
    the harvesting annotation's <Mode>, docs/annotations.md)."""
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    mode = next(m for m in root.iter("Mode") if m.get("variable") == "profile")
    return {item.get("name"): int(item.get("value")) for item in mode.iter("Item")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu", type=Path, default=ROOT / "dist" / "road.fmu")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "demo")
    args = ap.parse_args()
    if not args.fmu.is_file():
        raise SystemExit(f"{args.fmu} not found: run `make fmus` first")
    args.out.mkdir(parents=True, exist_ok=True)
    codes = profile_values(args.fmu)

    results = {}
    for name, (stop, extra) in PROFILES.items():
        start = {"profile": codes[name], **extra}
        results[name] = simulate_fmu(
            str(args.fmu), fmi_type="CoSimulation", stop_time=stop, output_interval=STEP, start_values=start, output=OUTPUTS
        )

    header = f"{'profile':<12} {'stop [s]':>8} {'peak |y| [mm]':>14} {'RMS y [mm]':>11} {'peak |y_dot| [m/s]':>19} {'RMS y_ddot [m/s2]':>18} {'peak |y_ddot| [m/s2]':>21}"
    print(header)
    print("-" * len(header))
    for name, r in results.items():
        rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
        print(
            f"{name:<12} {r['time'][-1]:8.2f} {1e3 * np.max(np.abs(r['y'])):14.3f} {1e3 * rms(r['y']):11.3f} "
            f"{np.max(np.abs(r['y_dot'])):19.4f} {rms(r['y_ddot']):18.4f} {np.max(np.abs(r['y_ddot'])):21.4f}"
        )

    csv_path = args.out / "road_profiles.csv"
    with csv_path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["profile", "time", *OUTPUTS])
        for name, r in results.items():
            for row in r:
                w.writerow([name, *(repr(float(row[c])) for c in ["time", *OUTPUTS])])

    fig, axes = plt.subplots(len(results), 2, figsize=(11, 2.2 * len(results)), squeeze=False)
    for (name, r), (ax_y, ax_a) in zip(results.items(), axes):
        ax_y.plot(r["time"], 1e3 * r["y"], lw=0.8)
        ax_y.set_ylabel(f"{name}\ny [mm]")
        ax_a.plot(r["time"], r["y_ddot"], lw=0.6, color="tab:red")
        ax_a.set_ylabel("y_ddot [m/s2]")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"road unit profiles ({args.fmu.name}, fmpy Co-Simulation, step {STEP * 1e3:g} ms)")
    fig.tight_layout()
    png_path = args.out / "road_profiles.png"
    fig.savefig(png_path, dpi=110)
    print(f"\nwrote {csv_path.relative_to(ROOT) if csv_path.is_relative_to(ROOT) else csv_path}")
    print(f"wrote {png_path.relative_to(ROOT) if png_path.is_relative_to(ROOT) else png_path}")


if __name__ == "__main__":
    main()
