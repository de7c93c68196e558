"""What other tools show of the units, read with fmpy (not with the
project's own description reader): display units, nominal values of the
states, min/max on outputs that physics bounds, and the icon.

Expected factors come from the definitions of the units (1 km/h = 1/3.6
m/s, g = 9.80665 m/s2 by the CGPM's standard value, ...), written here, not
from the builder's table. The bounds are checked against the bundled
scenarios' recorded outputs (harness run --record-all)."""

import math
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from conftest import fmu_file
from test_harness import read_results

ROOT = Path(__file__).resolve().parent.parent
HARNESS = ROOT / "target" / "release" / "harness"

# value shown in the display unit = factor * value in the unit (FMI 2.0, 2.2.2).
FACTORS = {
    ("m", "mm"): 1000.0,
    ("m/s", "km/h"): 3600.0 / 1000.0,
    ("m/s2", "g"): 1.0 / 9.80665,
    ("W", "mW"): 1000.0,
    ("J", "mJ"): 1000.0,
    ("rad", "deg"): 180.0 / math.pi,
    ("rad/s", "rpm"): 60.0 / (2.0 * math.pi),
    ("kg", "g"): 1000.0,
    ("N", "kN"): 0.001,
}


def test_display_units_nominals_and_icon(dist_fmu: Path):
    md = read_model_description(str(dist_fmu))
    units = {u.name: {d.name: d for d in u.displayUnits} for u in md.unitDefinitions}
    used = {v.unit for v in md.modelVariables if v.type == "Real" and v.unit}
    checked = 0
    for (unit, shown), factor in FACTORS.items():
        if unit in used:
            assert shown in units[unit], f"{dist_fmu.name}: unit {unit} offers no {shown}"
            d = units[unit][shown]
            assert float(d.factor) == pytest.approx(factor, rel=1e-12), (unit, shown, d.factor)
            assert float(d.offset or 0.0) == 0.0
            checked += 1
    assert checked >= 1, f"{dist_fmu.name} uses none of {sorted({u for u, _ in FACTORS})}"
    # A variable's displayUnit is one of its unit's display units.
    shown = [v for v in md.modelVariables if v.type == "Real" and v.displayUnit]
    for v in shown:
        assert v.displayUnit in units[v.unit], f"{v.name}: displayUnit {v.displayUnit} not under unit {v.unit}"
    # Every continuous state (a variable some derivative names) has a positive nominal.
    states = [v.derivative for v in md.modelVariables if v.derivative is not None]
    if dist_fmu.stem in ("road", "controller"):
        assert not states
    else:
        assert states, f"{dist_fmu.name} has no states"
    for s in states:
        assert s.nominal is not None and float(s.nominal) > 0.0, f"{dist_fmu.name}: state {s.name} has no nominal"
    # The icon: model.png at the archive's root, a PNG read back by matplotlib's reader.
    import matplotlib.image as mpimg
    with zipfile.ZipFile(dist_fmu) as z:
        png = z.read("model.png")
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    import io
    img = mpimg.imread(io.BytesIO(png), format="png")
    assert img.shape[0] == img.shape[1] >= 64, img.shape
    assert np.ptp(img[..., :3]) > 0.3, "the icon is a blank tile"


def test_the_shown_units_the_issue_names_are_on_the_variables():
    """mm, km/h, mW and g as the default display of the variables people
    look at: the road's height and speed, the harvested power, the accelerations."""
    want = {
        "road": {"y": "mm", "speed": "km/h", "y_ddot": "g"},
        "suspension": {"z_s": "mm", "a_u": "g"},
        "power_electronics": {"p_harvest": "mW", "e_harvested": "mJ"},
        "seat": {"a1": "g", "x1": "mm"},
    }
    for unit, names in want.items():
        md = read_model_description(str(fmu_file(unit)))
        by_name = {v.name: v for v in md.modelVariables}
        for name, shown in names.items():
            assert by_name[name].displayUnit == shown, (unit, name, by_name[name].displayUnit)


@pytest.mark.parametrize("scenario,stop", [("speed_bump_storage", 1.0), ("seat_regenerative", 2.0), ("full_vehicle_stack", 1.0)])
def test_declared_output_bounds_hold_in_the_bundled_scenarios(tmp_path, scenario, stop):
    """min/max on an output are promises; the recorded outputs of the
    bundled scenarios keep them, and at least one bounded output moves."""
    r = subprocess.run(
        [str(HARNESS), "run", str(ROOT / "scenarios" / f"{scenario}.toml"), "--record-all", "--stop", str(stop),
         "--out", str(tmp_path)],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stderr
    data = read_results(tmp_path / "results.csv")
    import tomllib
    instances = tomllib.loads((ROOT / "scenarios" / f"{scenario}.toml").read_text())["instances"]
    bounded = 0
    for inst, spec in instances.items():
        md = read_model_description(str((ROOT / "scenarios" / spec["fmu"]).resolve()))
        for v in md.modelVariables:
            col = f"{inst}.{v.name}"
            if v.causality != "output" or col not in data.dtype.names or (v.min is None and v.max is None):
                continue
            x = data[col]
            if v.min is not None:
                assert np.min(x) >= float(v.min), f"{col} = {np.min(x)} below its min {v.min}"
            if v.max is not None:
                assert np.max(x) <= float(v.max), f"{col} = {np.max(x)} above its max {v.max}"
            bounded += np.ptp(x) > 0
    assert bounded >= 1, f"{scenario}: no bounded output moves"
