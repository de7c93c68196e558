"""The demo as shipped (`make demo` runs scenarios/speed_bump_storage.toml):
within its run the storage circuit must charge, leave UVLO, raise PGOOD and
deliver energy to the LED, and every recorded sample must obey the circuit's
rules, checked here from the record and the scenario's own parameters, not
from the unit's code: the bridge of LEDs holds |v_p| within two diode drops
above v_rect, the buck switches at the UVLO thresholds, PGOOD needs the buck
on and the output near its set point, and the LED's energy is its power times
the time PGOOD is high."""

import tomllib
from pathlib import Path

import numpy as np

import pytest

from test_harness import SCENARIOS, harness, read_results

SCENARIO = SCENARIOS / "speed_bump_storage.toml"
# The LTC3588-1's thresholds (the unit's defaults, which the scenario keeps).
UVLO_RISE, UVLO_FALL, V_OUT_SET = 5.05, 4.04, 3.3


# The co-simulation (the demo), the in-process reference and the one-ODE
# master (Model Exchange): the same circuit rules hold in each. Before the
# bridge's turn-off indicator was fixed for Model Exchange and the composite
# (fmus/power_electronics/README.md, "Framework notes"), the bridge never left
# conduction in the last two: no UVLO exit, no LED, -1.4e-7 J harvested.
@pytest.mark.parametrize("how", [[], ["--reference"], ["--algorithm", "one-ode"]], ids=["cosim", "reference", "one_ode"])
def test_the_demo_charges_leaves_uvlo_raises_pgood_and_lights_the_led(tmp_path, how):
    pe = tomllib.loads(SCENARIO.read_text())["instances"]["power_electronics"]["parameters"]
    v_f, p_led = pe["v_f"], pe["load_power"]
    assert pe["load_on_time"] == pe["load_period"], "the demo's LED is always enabled"
    harness("run", SCENARIO, *how, "--out", tmp_path)
    r = read_results(tmp_path / "results.csv")
    t = r["time"]
    vp, vr, vo = r["power_electronics.v_p"], r["power_electronics.v_rect"], r["power_electronics.v_out"]
    on, pg = r["power_electronics.buck_on"] > 0.5, r["power_electronics.pgood"] > 0.5
    e_led = r["power_electronics.e_load"]

    # What a user must see within the run.
    assert on.any() and pg.any(), "the buck never left UVLO or PGOOD never rose"
    assert e_led[-1] > 0, "no energy reached the LED"

    # The bridge: the electrode stays within two LED drops above the input
    # capacitor, and reaches it when it conducts (at its peak).
    assert np.all(np.abs(vp) <= vr + 2 * v_f + 1e-6), "v_p beyond v_rect + 2 v_f"
    k = np.argmax(np.abs(vp))
    assert abs(abs(vp[k]) - vr[k] - 2 * v_f) < 0.01, f"peak |v_p| {abs(vp[k]):.4f} V at v_rect {vr[k]:.4f} V"

    # UVLO: the buck turns on between samples that straddle 5.05 V (v_rect
    # falls at once as the buck draws), off at 4.04 V.
    for i in np.flatnonzero(on[1:] & ~on[:-1]) + 1:
        assert max(vr[i - 1], vr[i]) >= UVLO_RISE - 0.05, f"on at {vr[i - 1]:.3f}..{vr[i]:.3f} V"
    for i in np.flatnonzero(~on[1:] & on[:-1]) + 1:
        assert min(vr[i - 1], vr[i]) <= UVLO_FALL + 0.02, f"off at {vr[i - 1]:.3f}..{vr[i]:.3f} V"
    assert np.all(vr[~on & (np.arange(len(t)) > 0)] < UVLO_RISE + 0.05), "in UVLO above uvlo_rise"

    # PGOOD: only with the buck on and the output within 10 % of 3.3 V.
    assert np.all(on[pg]), "PGOOD without the buck"
    assert np.all(vo[pg] >= 0.90 * V_OUT_SET - 1e-3), "PGOOD below 90 % of v_out_set"

    # The LED: its energy is its power times the time PGOOD is high (the
    # edges fall inside steps: one step's worth of error per edge).
    h = t[1] - t[0]
    t_lit = np.sum(pg[1:] | pg[:-1]) * h
    t_lit_min = np.sum(pg[1:] & pg[:-1]) * h
    assert p_led * t_lit_min - 1e-12 <= e_led[-1] <= p_led * t_lit + 1e-12, (
        f"LED energy {e_led[-1]:.4e} J, PGOOD high {t_lit_min:.4f}-{t_lit:.4f} s at {p_led} W"
    )
