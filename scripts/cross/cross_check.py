#!/usr/bin/env python3
"""Steps units' cross-built binaries beside binaries/linux64 and compares them.

The same C driver (scripts/cross/fmi2_driver.c) is compiled with gcc for the
host (binaries/linux64, run natively) and with the cross compiler of the
platform checked:

- win64: x86_64-w64-mingw32-gcc, binaries/win64/<id>.dll run under wine64;
- aarch64-linux: aarch64-linux-gnu-gcc, binaries/aarch64-linux/<id>.so run
  under qemu-aarch64 with the aarch64 glibc of /usr/aarch64-linux-gnu (-L).

Both runs start from the unit's start values and take --steps steps of the
DefaultExperiment's step size. Every Real input is driven by its own signal
(input_signals: two sines of distinct frequencies, a different pair for
every input, around the start value and scaled by the variable's nominal,
inside its min and max), written once to a binary file that both drivers
read, so both binaries see bit-identical inputs. Every Real output is
compared at every step, relative to its largest magnitude in the linux64
run. The binaries come from one source but are two compilers' code and two
C libraries' libm (glibc for x86_64 beside glibc for aarch64, or msvcrt), so
the values agree to rounding amplified by the units' dynamics, not bit for
bit: --rtol, default 1e-9 (the largest difference measured on the nine
units is in docs/architecture.md).

    python scripts/cross/cross_check.py --platform aarch64-linux --dist dist
    python scripts/cross/cross_check.py --platform win64 --dist dist road seat

Rust's std imports ProcessPrng from bcryptprimitives.dll, which Windows 10
and later have and Debian's wine 8.0 has not: for win64 a shim of that one
function (bcryptprimitives_shim.c) is built beside the driver, never into an
FMU. `make wine-check` and `make qemu-check` run it on every unit, and so
does tests/test_cross_binaries.py in `make test` where wine64 or qemu-aarch64
is installed. Exit status 1 when a unit differs or no output varies.
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import read_model_description

HERE = Path(__file__).resolve().parent
DRIVER = HERE / "fmi2_driver.c"
# Debian installs wine64's loader outside PATH.
WINE = shutil.which("wine64") or "/usr/lib/wine/wine64"
QEMU = shutil.which("qemu-aarch64") or shutil.which("qemu-aarch64-static") or "qemu-aarch64"
AARCH64_SYSROOT = Path("/usr/aarch64-linux-gnu")
DEFAULT_STEPS = 400
DEFAULT_RTOL = 1e-9


@dataclass(frozen=True)
class Platform:
    folder: str  # binaries/<folder>
    extension: str
    compiler: str  # the cross C compiler of the driver
    runner: str  # the program that runs the foreign driver
    packages: str  # what `make setup` installs for it (for the skip reasons)


PLATFORMS = {
    "win64": Platform("win64", "dll", "x86_64-w64-mingw32-gcc", WINE, "gcc-mingw-w64-x86-64 and wine64"),
    "aarch64-linux": Platform(
        "aarch64-linux",
        "so",
        "aarch64-linux-gnu-gcc",
        QEMU,
        "gcc-aarch64-linux-gnu, libc6-dev-arm64-cross and qemu-user",
    ),
}


def missing_tools(platform: str) -> str | None:
    """Why the platform cannot be checked on this machine, or None."""
    p = PLATFORMS[platform]
    absent = [tool for tool in ("gcc", p.compiler, p.runner) if not (shutil.which(tool) or os.access(tool, os.X_OK))]
    if platform == "aarch64-linux" and not (AARCH64_SYSROOT / "lib" / "ld-linux-aarch64.so.1").exists():
        absent.append(f"{AARCH64_SYSROOT}/lib/ld-linux-aarch64.so.1")
    if absent:
        return f"{', '.join(absent)} not found (`make setup` installs {p.packages})"
    return None


def run(cmd, **kw) -> str:
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed (exit {proc.returncode}):\n{proc.stderr[-3000:]}")
    return proc.stdout


def windows_path(path: Path) -> str:
    """A host path as wine's Z: drive shows it."""
    return "Z:" + str(path).replace("/", "\\")


class Drivers:
    """The driver built for the host and for the platform, in `tmp`."""

    def __init__(self, platform: str, tmp: Path):
        self.platform = PLATFORMS[platform]
        self.name = platform
        self.tmp = tmp
        run(["gcc", "-O1", "-o", tmp / "driver", DRIVER, "-ldl"])
        if platform == "win64":
            run([self.platform.compiler, "-O1", "-o", tmp / "driver.exe", DRIVER])
            # wine 8.0 lacks bcryptprimitives.dll (see the shim's source); Windows 10+ has it.
            shim = HERE / "bcryptprimitives_shim.c"
            run([self.platform.compiler, "-O1", "-shared", "-o", tmp / "bcryptprimitives.dll", shim, "-ladvapi32"])
            self.env = dict(os.environ, WINEPREFIX=str(tmp / "wineprefix"), WINEDEBUG="-all")
        else:
            run([self.platform.compiler, "-O1", "-o", tmp / "driver.aarch64", DRIVER, "-ldl"])
            self.env = None

    def native(self, library: Path, args: list[str]) -> list[str]:
        return [str(self.tmp / "driver"), str(library), *args]

    def foreign(self, library: Path, args: list[str]) -> list[str]:
        """The command that runs the platform's driver; paths in `args` that
        are files of `tmp` are given as the platform sees them."""
        if self.name == "win64":
            mapped = [windows_path(Path(a)) if a.startswith(str(self.tmp)) and "://" not in a else a for a in args]
            return [self.platform.runner, str(self.tmp / "driver.exe"), windows_path(library), *mapped]
        return [self.platform.runner, "-L", str(AARCH64_SYSROOT), str(self.tmp / "driver.aarch64"), str(library), *args]


def _attribute(variable, name: str) -> float | None:
    """A Real variable's attribute, from its declared type when it has none of its own."""
    value = getattr(variable, name, None)
    if value is None and variable.declaredType is not None:
        value = getattr(variable.declaredType, name, None)
    return None if value is None else float(value)


# Inputs driven around another centre than their start value, where the start
# value leaves every output constant: bldc_actuator's r_set starts at 1 MOhm,
# above r_open (10 Ohm), so its phases are open, no current flows and every
# output is exactly 0 (its closed-form electrical step computes them so); at
# 2 Ohm it brakes and its currents, force and energies move.
CENTRES = {"bldc_actuator": {"r_set": 2.0}}


def input_signals(inputs, steps: int, centres: dict[str, float] | None = None) -> np.ndarray:
    """(steps + 1) x len(inputs) values, row k at the communication point k.

    Input i is 0.6 sin(2 pi a_i k / steps) + 0.4 sin(2 pi b_i k / steps + 1)
    scaled to an amplitude A around a centre c, with a_i = 1 + 1.5 i and
    b_i = a_i + 0.7 cycles over the run: no two frequencies are the same
    (the a_i end in .0 or .5, the b_i in .7 or .2), and at 400 steps up to
    30 inputs have 8 samples a period or more. A is half the nominal (1 when
    none is declared), and at most a quarter of max - min; c is the start
    value (or the unit's entry in CENTRES) moved inside [min + A, max - A].
    """
    k = np.arange(steps + 1)
    u = np.empty((steps + 1, len(inputs)))
    for i, v in enumerate(inputs):
        lo, hi = _attribute(v, "min"), _attribute(v, "max")
        nominal = _attribute(v, "nominal") or 1.0
        amplitude = 0.5 * abs(nominal)
        if lo is not None and hi is not None:
            amplitude = min(amplitude, 0.25 * (hi - lo))
        centre = float(v.start) if v.start is not None else 0.0
        centre = (centres or {}).get(v.name, centre)
        if lo is not None:
            centre = max(centre, lo + amplitude)
        if hi is not None:
            centre = min(centre, hi - amplitude)
        a = 1.0 + 1.5 * i
        b = a + 0.7
        shape = 0.6 * np.sin(2 * math.pi * a * k / steps) + 0.4 * np.sin(2 * math.pi * b * k / steps + 1.0)
        u[:, i] = centre + amplitude * shape
    return u


@dataclass
class Comparison:
    unit: str
    inputs: int
    outputs: int
    varying: int  # outputs that take more than one value in the linux64 run
    rows: int
    step: float
    worst: float  # largest |foreign - linux64| / the output's largest |linux64|
    where: str
    native_seconds: float
    foreign_seconds: float

    def line(self, platform: str, rtol: float) -> str:
        return (
            f"{self.unit}: {self.inputs} Real inputs driven, {self.outputs} Real outputs ({self.varying} varying) "
            f"x {self.rows} steps of {self.step:g} s; largest difference {platform} - linux64 {self.worst:.3g} "
            f"of the output's range{' (' + self.where + ')' if self.where else ''}; "
            f"{'ok' if self.ok(rtol) else 'DIFFERS' if self.varying else 'NO OUTPUT VARIES'} "
            f"[linux64 {self.native_seconds:.2f} s, {platform} {self.foreign_seconds:.2f} s]"
        )

    def ok(self, rtol: float) -> bool:
        return self.worst <= rtol and self.varying > 0


def compare_unit(fmu: Path, drivers: Drivers, steps: int) -> Comparison:
    """Runs one FMU's linux64 binary and its binary of the drivers' platform."""
    unit = fmu.stem
    md = read_model_description(str(fmu))
    ident = md.coSimulation.modelIdentifier
    reals = [v for v in md.modelVariables if v.type == "Real"]
    inputs = [v for v in reals if v.causality == "input"]
    outputs = [v for v in reals if v.causality == "output"]
    h = float(md.defaultExperiment.stepSize)
    root = drivers.tmp / unit
    with zipfile.ZipFile(fmu) as z:
        z.extractall(root)
    foreign_lib = root / "binaries" / drivers.platform.folder / f"{ident}.{drivers.platform.extension}"
    if not foreign_lib.is_file():
        raise RuntimeError(f"{fmu} has no binaries/{drivers.platform.folder}/{foreign_lib.name}")
    u = input_signals(inputs, steps, CENTRES.get(unit))
    u_file = root / "inputs.bin"
    u.astype("<f8").tofile(u_file)
    vrs = [str(v.valueReference) for v in inputs + outputs]
    width = 1 + len(outputs)

    def stepped(cmd, out_file: Path, env=None) -> tuple[np.ndarray, float]:
        t0 = time.perf_counter()
        run(cmd, env=env)
        seconds = time.perf_counter() - t0
        y = np.fromfile(out_file, dtype="<f8")
        if y.size != (steps + 1) * width:
            raise RuntimeError(f"{unit}: {out_file.name} holds {y.size} values, not {steps + 1} x {width}")
        return y.reshape(steps + 1, width), seconds

    def args(out_file: Path) -> list[str]:
        uri = (root / "resources").as_uri()
        return [md.guid, uri, repr(h), str(steps), str(u_file), str(out_file), str(len(inputs)), *vrs]

    linux64_lib = root / "binaries" / "linux64" / f"{ident}.so"
    native, t_native = stepped(drivers.native(linux64_lib, args(root / "linux64.bin")), root / "linux64.bin")
    foreign, t_foreign = stepped(
        drivers.foreign(foreign_lib, args(root / "foreign.bin")), root / "foreign.bin", env=drivers.env
    )
    if not np.array_equal(native[:, 0], foreign[:, 0]):
        raise RuntimeError(f"{unit}: the communication points differ between the two drivers")
    worst, where = 0.0, ""
    for j, v in enumerate(outputs, start=1):
        if not (np.all(np.isfinite(native[:, j])) and np.all(np.isfinite(foreign[:, j]))):
            raise RuntimeError(f"{unit}: output {v.name} is not finite in the linux64 or the {drivers.name} run")
        scale = max(float(np.max(np.abs(native[:, j]))), 1e-300)
        d = np.abs(foreign[:, j] - native[:, j]) / scale
        k = int(np.argmax(d))
        if d[k] > worst:
            worst, where = float(d[k]), f"{v.name} at t = {native[k, 0]:g}"
    varying = sum(1 for j in range(1, width) if np.ptp(native[:, j]) > 0)
    return Comparison(unit, len(inputs), len(outputs), varying, steps + 1, h, worst, where, t_native, t_foreign)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("units", nargs="*", help="units to check (dist/<unit>.fmu); every dist/*.fmu when none are given")
    ap.add_argument("--platform", choices=sorted(PLATFORMS), required=True, help="the cross-built binaries to check")
    ap.add_argument("--dist", type=Path, default=Path("dist"), help="folder of the FMUs")
    ap.add_argument("--steps", type=int, default=DEFAULT_STEPS, help="communication steps per unit")
    ap.add_argument(
        "--rtol", type=float, default=DEFAULT_RTOL, help="tolerance, relative to each output's largest magnitude"
    )
    args = ap.parse_args()
    reason = missing_tools(args.platform)
    if reason:
        sys.exit(f"cross_check: cannot check {args.platform}: {reason}")
    fmus = [args.dist / f"{u}.fmu" for u in args.units] or sorted(args.dist.glob("*.fmu"))
    if not fmus:
        sys.exit(f"cross_check: no FMU in {args.dist} (make dist writes them)")
    failed = False
    with tempfile.TemporaryDirectory(prefix=f"cross-check-{args.platform}-") as tmp:
        drivers = Drivers(args.platform, Path(tmp))
        for fmu in fmus:
            try:
                c = compare_unit(fmu, drivers, args.steps)
            except RuntimeError as e:
                print(f"{fmu.stem}: {e}")
                failed = True
                continue
            print(c.line(args.platform, args.rtol))
            failed |= not c.ok(args.rtol)
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
