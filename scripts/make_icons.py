#!/usr/bin/env python3
"""Draws each unit's icon, fmus/<unit>/model.png (FMI 2.0, 2.1: the archive's
root model.png), with matplotlib: a tile in the unit's colour, its name, and
a pictogram of what it models. fmu-pack copies the file into the FMU; rerun
this script (and commit the PNGs) when a unit is added or renamed.

    python scripts/make_icons.py            # every unit under fmus/
"""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, FancyBboxPatch, Rectangle  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SIZE = 128  # pixels, square


def road(ax):
    x = np.linspace(0.1, 0.9, 200)
    ax.plot(x, 0.42 + 0.12 * np.exp(-((x - 0.5) / 0.08) ** 2), color="white", lw=3)


def spring(ax, x0=0.5, y0=0.3, y1=0.62, w=0.1, n=5):
    y = np.linspace(y0, y1, 2 * n + 1)
    x = x0 + w * np.array([0 if k in (0, 2 * n) else (1 if k % 2 else -1) for k in range(2 * n + 1)])
    ax.plot(x, y, color="white", lw=2.5)


def suspension(ax):
    ax.add_patch(Rectangle((0.3, 0.62), 0.4, 0.1, color="white"))
    spring(ax)
    ax.add_patch(Circle((0.5, 0.24), 0.07, color="white"))


def full_vehicle(ax):
    x = [0.12, 0.2, 0.32, 0.66, 0.8, 0.88, 0.88, 0.12, 0.12]
    y = [0.38, 0.5, 0.62, 0.62, 0.5, 0.46, 0.38, 0.38, 0.38]
    ax.plot(x, y, color="white", lw=3)
    for cx in (0.28, 0.72):
        ax.add_patch(Circle((cx, 0.34), 0.07, color="white"))


def piezo_beam(ax):
    ax.add_patch(Rectangle((0.12, 0.3), 0.08, 0.34, color="white"))
    x = np.linspace(0.2, 0.8, 50)
    ax.plot(x, 0.5 - 0.12 * ((x - 0.2) / 0.6) ** 2, color="white", lw=4)
    ax.add_patch(Rectangle((0.76, 0.33), 0.08, 0.07, color="white"))


def piezo_stack(ax):
    for k in range(6):
        ax.add_patch(Rectangle((0.34, 0.26 + 0.065 * k), 0.32, 0.045, color="white"))


def power_electronics(ax):
    ax.plot([0.15, 0.42], [0.45, 0.45], color="white", lw=2.5)
    ax.plot([0.58, 0.85], [0.45, 0.45], color="white", lw=2.5)
    ax.plot([0.42, 0.42], [0.28, 0.62], color="white", lw=4)
    ax.plot([0.58, 0.58], [0.28, 0.62], color="white", lw=4)


def seat(ax):
    ax.plot([0.3, 0.6, 0.6], [0.34, 0.34, 0.68], color="white", lw=4)
    spring(ax, x0=0.42, y0=0.18, y1=0.34, w=0.06, n=3)
    ax.add_patch(Circle((0.45, 0.6), 0.06, color="white"))


def bldc_actuator(ax):
    ax.add_patch(Circle((0.5, 0.45), 0.17, fill=False, color="white", lw=3))
    ax.add_patch(Circle((0.5, 0.45), 0.04, color="white"))
    ax.plot([0.5, 0.85], [0.45, 0.6], color="white", lw=3)


def controller(ax):
    t = np.linspace(0.12, 0.88, 9)
    ax.step(t, 0.4 + 0.1 * np.sin(7 * t), where="post", color="white", lw=3)


PICTOGRAMS = {
    "road": ("#6d6d6d", road),
    "suspension": ("#2b6cb0", suspension),
    "full_vehicle": ("#2c5282", full_vehicle),
    "piezo_beam": ("#c05621", piezo_beam),
    "piezo_stack": ("#b7791f", piezo_stack),
    "power_electronics": ("#2f855a", power_electronics),
    "seat": ("#6b46c1", seat),
    "bldc_actuator": ("#9b2c2c", bldc_actuator),
    "controller": ("#2d3748", controller),
}


def plain(ax):
    pass


def icon(unit: str, path: Path):
    colour, draw = PICTOGRAMS.get(unit, ("#4a5568", plain))
    fig = plt.figure(figsize=(1, 1), dpi=SIZE)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    ax.add_patch(FancyBboxPatch((0.04, 0.04), 0.92, 0.92, boxstyle="round,pad=0,rounding_size=0.12", color=colour))
    draw(ax)
    ax.text(0.5, 0.84, unit.replace("_", " "), ha="center", va="center", color="white", fontsize=7.5 if len(unit) <= 14 else 6.0, weight="bold")
    fig.savefig(path, dpi=SIZE, transparent=True, metadata={"Software": None})
    plt.close(fig)


def main():
    units = sorted(p.parent.name for p in (ROOT / "fmus").glob("*/Cargo.toml"))
    for unit in sorted(set(units) - set(PICTOGRAMS)):
        print(f"make_icons: no pictogram for {unit} in PICTOGRAMS: its icon is the name on a plain tile")
    for unit in units:
        out = ROOT / "fmus" / unit / "model.png"
        icon(unit, out)
        print(f"make_icons: wrote {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
