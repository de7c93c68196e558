"""road: instances of one track in one process share their tiles (fmpy loads
an extracted FMU's library once for all its instances), and every output is
bit for bit what the instance computes alone.

full_vehicle_stack's case: iso8608 at 5 m/s, a front wheel and a rear one
0.5628 s behind on the same seed, stepped at 2.5e-4 s to past the delay.
The pair runs from one extraction (one library: shared tiles), each
reference from an extraction of its own (another copy of the library: tiles
of its own). The comparison is of the hex floats of y, y_dot, y_ddot.
"""

from __future__ import annotations

import pytest

from conftest import LogCapture, extracted, fmu_file, model_description, unique_instance_name

STEP = 2.5e-4
STEPS = 3200  # 0.8 s: the rear wheel reads the front's tiles from 0.5628 s on
PARAMS = {"profile": 3, "iso_class": 3, "speed": 5.0, "seed": 1}  # 3: iso8608
DELAY = 0.5628


def _slave(unzipdir: str, md, delay: float):
    from fmpy.fmi2 import FMU2Slave

    capture = LogCapture(unique_instance_name("road-shared"))
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=capture.instance_name)
    s.instantiate(callbacks=capture.callbacks)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    for name, value in PARAMS.items():
        if isinstance(value, int):
            s.setInteger([vr[name]], [value])
        else:
            s.setReal([vr[name]], [value])
    s.setReal([vr["delay"]], [delay])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s, capture


def _run(slaves, md) -> list[list[list[str]]]:
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [vr["y"], vr["y_dot"], vr["y_ddot"]]
    rows = [[] for _ in slaves]
    for n in range(STEPS):
        for k, s in enumerate(slaves):
            s.doStep(currentCommunicationPoint=n * STEP, communicationStepSize=STEP)
            rows[k].append([float(x).hex() for x in s.getReal(outs)])
    return rows


def test_a_front_and_a_rear_wheel_in_one_library_give_each_its_lone_outputs():
    path = fmu_file("road")
    md = model_description(path)
    if md.modelName != "road":
        pytest.fail(f"{path}: model {md.modelName}")
    shared_dir = extracted(path)
    front, cf = _slave(shared_dir, md, 0.0)
    rear, cr = _slave(shared_dir, md, DELAY)
    lone_front, clf = _slave(extracted(path), md, 0.0)
    lone_rear, clr = _slave(extracted(path), md, DELAY)
    try:
        # The premise: one library for the pair, another for each lone one.
        assert front.dll._handle == rear.dll._handle
        assert len({front.dll._handle, lone_front.dll._handle, lone_rear.dll._handle}) == 3
        pair = _run([front, rear], md)
        alone = _run([lone_front], md) + _run([lone_rear], md)
    finally:
        for s in (front, rear, lone_front, lone_rear):
            s.terminate()
            s.freeInstance()
    for name, got, want in [("front", pair[0], alone[0]), ("rear", pair[1], alone[1])]:
        assert len(got) == len(want) == STEPS
        bad = [n for n in range(STEPS) if got[n] != want[n]]
        assert not bad, f"{name}: {len(bad)} steps differ, first at t = {bad[0] * STEP} s: {got[bad[0]]} against {want[bad[0]]}"
    # The rear wheel rests until its delay, then moves on the front's road.
    lag = round(DELAY / STEP)
    assert pair[1][lag - 10] == pair[1][0] and pair[1][lag + 10] != pair[1][0]
