"""Every unit's cross-built binaries stepped beside its binaries/linux64.

binaries/win64 under wine64 and binaries/aarch64-linux under qemu-aarch64,
each through the C driver of scripts/cross/ with every Real input driven
(scripts/cross/cross_check.py, which `make wine-check` and `make qemu-check`
run too), compared output by output with the linux64 library stepped by the
same driver natively. A platform whose runner or cross compiler is missing
is skipped with the reason (`make setup` installs them), as is an FMU
without the platform's folder.
"""

from __future__ import annotations

import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts" / "cross"))
import cross_check  # noqa: E402


@pytest.fixture(scope="module", params=sorted(cross_check.PLATFORMS))
def drivers(request, tmp_path_factory) -> cross_check.Drivers:
    reason = cross_check.missing_tools(request.param)
    if reason:
        pytest.skip(f"cannot step the {request.param} binaries here: {reason}")
    return cross_check.Drivers(request.param, tmp_path_factory.mktemp(request.param))


def _real(fmu: Path, causality: str):
    return [v for v in read_model_description(str(fmu)).modelVariables if v.type == "Real" and v.causality == causality]


def test_cross_binary_steps_as_linux64(drivers: cross_check.Drivers, dist_fmu: Path):
    folder = f"binaries/{drivers.platform.folder}/"
    with zipfile.ZipFile(dist_fmu) as z:
        if not any(n.startswith(folder) for n in z.namelist()):
            # fmu-pack always writes it: test_all_fmus.py's archive test fails for this FMU.
            pytest.skip(f"{dist_fmu} has no {folder} (not packaged by this fmu-pack)")
    c = cross_check.compare_unit(dist_fmu, drivers, cross_check.DEFAULT_STEPS)
    print(c.line(drivers.name, cross_check.DEFAULT_RTOL))
    assert c.inputs == len(_real(dist_fmu, "input")), "every Real input is driven"
    assert c.outputs == len(_real(dist_fmu, "output")) > 0
    # Outputs that stay constant would compare nothing.
    assert c.varying > 0, f"{dist_fmu.stem}: no Real output varies over {c.rows} steps: {c.line(drivers.name, 0)}"
    assert c.worst <= cross_check.DEFAULT_RTOL, c.line(drivers.name, cross_check.DEFAULT_RTOL)


def test_every_input_signal_varies_inside_its_bounds(dist_fmu: Path):
    """The drive of cross_check: each Real input moves, stays within its
    min and max, and no two inputs share a frequency (the spectra's peaks)."""
    inputs = _real(dist_fmu, "input")
    steps = cross_check.DEFAULT_STEPS
    u = cross_check.input_signals(inputs, steps)
    assert u.shape == (steps + 1, len(inputs))
    peaks = set()
    for i, v in enumerate(inputs):
        lo = cross_check._attribute(v, "min")
        hi = cross_check._attribute(v, "max")
        assert np.ptp(u[:, i]) > 0, f"{dist_fmu.stem}: input {v.name} is constant"
        assert lo is None or u[:, i].min() >= lo, f"{dist_fmu.stem}: input {v.name} below its min {lo}"
        assert hi is None or u[:, i].max() <= hi, f"{dist_fmu.stem}: input {v.name} above its max {hi}"
        spectrum = np.abs(np.fft.rfft((u[:, i] - u[:, i].mean()) * np.hanning(steps + 1)))
        peaks.add(int(np.argmax(spectrum)))
    assert len(peaks) == len(inputs), f"{dist_fmu.stem}: inputs share their strongest frequency"
