#!/usr/bin/env python3
"""Runs units' binaries/win64 DLLs under wine and compares them with binaries/linux64.

The same C driver (scripts/win64/fmi2_driver.c) is compiled twice: with gcc
for Linux (dlopen) and with mingw-w64 for Windows (LoadLibrary). Each FMU is
extracted; the Linux build steps binaries/linux64/<id>.so natively, the
Windows build steps binaries/win64/<id>.dll under wine64, both from the
unit's start values with the DefaultExperiment's step size, and every Real
output is compared at every step. The two binaries come from one source but
two compilers' code generation and two C runtimes' libm, so the values agree
to rounding, not bit for bit: --rtol (default 1e-9) of the output's largest
magnitude.

    python scripts/win64/wine_check.py --dist dist road full_vehicle

Rust's std imports ProcessPrng from bcryptprimitives.dll, which Windows 10
and later have and Debian's wine 8.0 has not: a shim of that one function
(bcryptprimitives_shim.c) is built beside the driver, never into an FMU.

Needs gcc, x86_64-w64-mingw32-gcc and wine64 (Debian: /usr/lib/wine/wine64);
`make wine-check` runs it. Exit status 1 when a unit differs.
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

from fmpy import read_model_description

HERE = Path(__file__).resolve().parent
WINE = shutil.which("wine64") or "/usr/lib/wine/wine64"


def run(cmd, **kw):
    proc = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if proc.returncode != 0:
        sys.exit(f"wine_check: {' '.join(map(str, cmd))} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    return proc.stdout


def rows(text):
    return [[float(x) for x in line.split(",")] for line in text.splitlines() if line.strip()]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("units", nargs="*", default=["road", "full_vehicle"], help="units to check (dist/<unit>.fmu)")
    ap.add_argument("--dist", type=Path, default=Path("dist"), help="folder of the FMUs")
    ap.add_argument("--steps", type=int, default=200, help="communication steps per unit")
    ap.add_argument("--rtol", type=float, default=1e-9, help="tolerance, relative to each output's largest magnitude")
    args = ap.parse_args()
    failed = False
    with tempfile.TemporaryDirectory(prefix="wine-check-") as tmp:
        tmp = Path(tmp)
        env = dict(os.environ, WINEPREFIX=str(tmp / "wineprefix"), WINEDEBUG="-all")
        run(["gcc", "-O1", "-o", tmp / "driver", HERE / "fmi2_driver.c", "-ldl"])
        run(["x86_64-w64-mingw32-gcc", "-O1", "-o", tmp / "driver.exe", HERE / "fmi2_driver.c"])
        # wine 8.0 lacks bcryptprimitives.dll (see the shim's source); Windows 10+ has it.
        shim = ["-shared", "-o", tmp / "bcryptprimitives.dll", HERE / "bcryptprimitives_shim.c", "-ladvapi32"]
        run(["x86_64-w64-mingw32-gcc", "-O1", *shim])
        for unit in args.units:
            fmu = args.dist / f"{unit}.fmu"
            md = read_model_description(str(fmu))
            ident = md.coSimulation.modelIdentifier
            outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
            vrs = [str(v.valueReference) for v in outputs]
            h = float(md.defaultExperiment.stepSize)
            root = tmp / unit
            with zipfile.ZipFile(fmu) as z:
                z.extractall(root)
            uri = (root / "resources").as_uri()
            common = [md.guid, uri, str(h), str(args.steps), *vrs]
            t0 = time.perf_counter()
            linux = rows(run([tmp / "driver", root / "binaries/linux64" / f"{ident}.so", *common]))
            t1 = time.perf_counter()
            dll = "Z:" + str(root / "binaries/win64" / f"{ident}.dll").replace("/", "\\")
            windows = rows(run([WINE, tmp / "driver.exe", dll, *common], env=env))
            t2 = time.perf_counter()
            if len(linux) != len(windows):
                print(f"{unit}: {len(linux)} rows on linux64, {len(windows)} under wine")
                failed = True
                continue
            worst, where = 0.0, ""
            for j, v in enumerate(outputs, start=1):
                scale = max(max(abs(r[j]) for r in linux), 1e-300)
                for a, b in zip(linux, windows):
                    d = abs(a[j] - b[j]) / scale
                    if d > worst:
                        worst, where = d, f"{v.name} at t = {a[0]:g}"
            moving = sum(1 for j in range(1, len(outputs) + 1) if len({r[j] for r in linux}) > 1)
            ok = worst <= args.rtol
            failed |= not ok
            print(
                f"{unit}: {len(outputs)} Real outputs ({moving} varying) x {len(linux)} steps of {h:g} s; "
                f"largest difference win64 - linux64 {worst:.3g} of the output's range"
                f"{' (' + where + ')' if where else ''}; {'ok' if ok else 'DIFFERS'} "
                f"[linux64 {t1 - t0:.2f} s, wine {t2 - t1:.2f} s]"
            )
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
