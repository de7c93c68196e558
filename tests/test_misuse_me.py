"""Misuse of the FMI 2.0 Model Exchange functions, through fmpy's low-level FMU2Model.

As in test_misuse.py (which covers Co-Simulation): each misuse must return
fmi2Error (fmpy raises FMICallException), log a reason naming the culprit,
and never crash. Every unit runs all the scenarios in one child Python
process (this file is also a script: `python test_misuse_me.py FMU`), which
prints one `RESULT: {json}` line: per scenario the status and the logged
error messages of the call, and whether a correct call still works after it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import LogCapture, extracted, fmu_file, model_description, unique_instance_name

FMI2_ERROR = 3
MARK = "RESULT: "
UNITS = ["suspension", "power_electronics", "controller", "bldc_actuator"]

# ====================================================================== child side


def _status(fn) -> int:
    from fmpy.fmi1 import FMICallException

    try:
        r = fn()
        # A raw call (`_raw`) returns its status; fmpy's wrappers raise on an error.
        return r if isinstance(r, int) else 0
    except FMICallException as e:
        return int(e.status)


def _raw(fmu, name: str, argtypes: list, *args) -> int:
    """Calls an FMI function of the library that fmpy's class for the other kind does not wrap."""
    from ctypes import c_int

    f = getattr(fmu.dll, name)
    f.argtypes, f.restype = argtypes, c_int
    return int(f(*args))


_UNZIPPED: dict = {}


def _model(path: Path, md, kind: str = "me"):
    """An instance of either kind, both from one extracted copy (so one library, one registry of states)."""
    from fmpy.fmi2 import FMU2Model, FMU2Slave

    if path not in _UNZIPPED:
        _UNZIPPED[path] = extracted(path)
    cap = LogCapture(unique_instance_name(kind))
    cls = FMU2Model if kind == "me" else FMU2Slave
    ident = md.modelExchange.modelIdentifier if kind == "me" else md.coSimulation.modelIdentifier
    fmu = cls(guid=md.guid, unzipDirectory=_UNZIPPED[path], modelIdentifier=ident, instanceName=cap.instance_name)
    fmu.instantiate(callbacks=cap.callbacks)
    return fmu, cap


def _initialized(fmu):
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()  # Model Exchange: now in event mode


def _errors(cap: LogCapture, start: int) -> list[str]:
    return [m for st, _, m in cap.messages[start:] if st >= FMI2_ERROR]


def child(path: Path) -> dict:
    import numpy as np
    from fmpy.fmi2 import fmi2FMUstate

    md = model_description(path)
    nx, nz = md.numberOfContinuousStates, md.numberOfEventIndicators
    from ctypes import POINTER, c_double, c_int, c_size_t, c_void_p

    buf = lambda n: np.zeros(max(n, 1))  # noqa: E731
    ptr = lambda a: a.ctypes.data_as(POINTER(c_double))  # noqa: E731
    out: dict = {"nx": nx, "nz": nz}

    def case(name, fmu, cap, fn, then=None):
        start = len(cap.messages)
        out[name] = {"status": _status(fn), "errors": _errors(cap, start)}
        if then is not None:
            out[name]["after"] = _status(then)

    dx, x, z = buf(nx + 1), buf(nx + 1), buf(nz + 1)
    fmu, cap = _model(path, md)
    case("derivatives_before_init", fmu, cap, lambda: fmu.getDerivatives(ptr(dx), nx))
    case("indicators_before_init", fmu, cap, lambda: fmu.getEventIndicators(ptr(z), nz))
    case("set_time_before_init", fmu, cap, lambda: fmu.setTime(0.0))
    _initialized(fmu)
    case("set_states_in_event_mode", fmu, cap, lambda: fmu.setContinuousStates(ptr(x), nx))
    case("step_of_co_simulation", fmu, cap, lambda: _raw(fmu, "fmi2DoStep", [c_void_p, c_double, c_double, c_int], fmu.component, 0.0, 1e-3, 1))
    case("completed_step_in_event_mode", fmu, cap, lambda: fmu.completedIntegratorStep())
    case("set_time_nan", fmu, cap, lambda: fmu.setTime(float("nan")), then=lambda: fmu.setTime(0.0))
    fmu.newDiscreteStates()
    fmu.enterContinuousTimeMode()
    case("new_discrete_states_in_continuous_time", fmu, cap, lambda: fmu.newDiscreteStates())
    case("enter_continuous_time_twice", fmu, cap, lambda: fmu.enterContinuousTimeMode())
    case("derivatives_too_many", fmu, cap, lambda: fmu.getDerivatives(ptr(dx), nx + 1),
         then=lambda: fmu.getDerivatives(ptr(dx), nx))
    case("indicators_too_many", fmu, cap, lambda: fmu.getEventIndicators(ptr(z), nz + 1),
         then=lambda: fmu.getEventIndicators(ptr(z), nz))
    case("states_too_many", fmu, cap, lambda: fmu.setContinuousStates(ptr(x), nx + 1))
    fmu.getContinuousStates(ptr(x), nx)
    before = x[:nx].copy()
    if nx > 0:
        bad = x.copy()
        bad[nx - 1] = float("nan")
        case("state_nan", fmu, cap, lambda: fmu.setContinuousStates(ptr(bad), nx),
             then=lambda: fmu.getContinuousStates(ptr(x), nx))
        out["state_nan"]["kept"] = bool(np.array_equal(x[:nx], before))
    case("time_before_last_event", fmu, cap, lambda: fmu.setTime(-1.0), then=lambda: fmu.setTime(1e-3))
    # FMU states: freed, then used; a Co-Simulation instance's state.
    state = fmu.getFMUstate()
    freed = fmi2FMUstate(state.value)
    fmu.freeFMUstate(state)
    case("set_freed_state", fmu, cap, lambda: fmu.setFMUstate(freed))
    case("free_freed_state", fmu, cap, lambda: fmu.freeFMUstate(fmi2FMUstate(freed.value)))
    cs, cs_cap = _model(path, md, "cs")
    _initialized(cs)
    cs_state = cs.getFMUstate()
    case("state_of_co_simulation", fmu, cap, lambda: fmu.setFMUstate(cs_state))
    blob = cs.serializeFMUstate(cs_state)
    case("serialized_state_of_co_simulation", fmu, cap, lambda: fmu.deSerializeFMUstate(blob))
    # A Model Exchange function called on the Co-Simulation instance.
    case("derivatives_of_co_simulation", cs, cs_cap, lambda: _raw(cs, "fmi2GetDerivatives", [c_void_p, POINTER(c_double), c_size_t], cs.component, ptr(dx), nx))
    cs.freeFMUstate(cs_state)
    cs.freeInstance()
    # The Model Exchange instance still works after all of it.
    out["works_after"] = _status(lambda: (fmu.setTime(2e-3), fmu.getDerivatives(ptr(dx), nx),
                                          fmu.enterEventMode(), fmu.newDiscreteStates(),
                                          fmu.enterContinuousTimeMode()))
    fmu.terminate()
    fmu.freeInstance()
    out["names"] = [v.name for v in md.modelVariables]
    return out


# ====================================================================== test side


@pytest.fixture(scope="module", params=UNITS)
def result(request) -> dict:
    path = fmu_file(request.param)
    proc = subprocess.run([sys.executable, __file__, str(path)], cwd=Path(__file__).parent, capture_output=True, text=True)
    assert proc.returncode == 0, f"{path.name}: the child exited with {proc.returncode} (a crash if negative)\n{proc.stderr[-4000:]}"
    lines = [l for l in proc.stdout.splitlines() if l.startswith(MARK)]
    assert lines, f"no result:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
    return json.loads(lines[-1][len(MARK):])


# scenario -> words its logged reason must contain
REFUSALS = {
    "derivatives_before_init": ["fmi2GetDerivatives is not allowed in the instantiated state"],
    "indicators_before_init": ["fmi2GetEventIndicators is not allowed in the instantiated state"],
    "set_time_before_init": ["fmi2SetTime is not allowed in the instantiated state"],
    "set_states_in_event_mode": ["fmi2SetContinuousStates is not allowed in the event mode state"],
    "step_of_co_simulation": ["fmi2DoStep is not allowed in the event mode state"],
    "completed_step_in_event_mode": ["fmi2CompletedIntegratorStep is not allowed in the event mode state"],
    "set_time_nan": ["fmi2SetTime: time = NaN s is not finite"],
    "new_discrete_states_in_continuous_time": ["fmi2NewDiscreteStates is not allowed in the continuous-time mode state"],
    "enter_continuous_time_twice": ["fmi2EnterContinuousTimeMode is not allowed in the continuous-time mode state"],
    "derivatives_too_many": ["fmi2GetDerivatives: derivatives: {nx1} values given; this FMU has {nx}"],
    "indicators_too_many": ["fmi2GetEventIndicators: eventIndicators: {nz1} values given; this FMU has {nz}"],
    "states_too_many": ["fmi2SetContinuousStates: x: {nx1} values given; this FMU has {nx}"],
    "time_before_last_event": ["fmi2SetTime: time = -1 s is before the last event at 0 s"],
    "set_freed_state": ["fmi2SetFMUstate: FMUstate", "is not a live state of this FMU"],
    "free_freed_state": ["fmi2FreeFMUstate: FMUstate", "is not a live state of this FMU"],
    "state_of_co_simulation": [
        "fmi2SetFMUstate: the FMU state was saved by a Co-Simulation instance; this instance is Model Exchange"
    ],
    "serialized_state_of_co_simulation": [
        "fmi2DeSerializeFMUstate: the serialized FMU state was saved by a Co-Simulation instance; this instance is Model Exchange"
    ],
    "derivatives_of_co_simulation": [
        "fmi2GetDerivatives is not allowed in the step complete state",
    ],
}


@pytest.mark.parametrize("scenario", sorted(REFUSALS))
def test_misuse_is_refused_with_a_reason(result, scenario):
    r = result[scenario]
    assert r["status"] == FMI2_ERROR, f"{scenario}: status {r['status']}, expected fmi2Error"
    text = "\n".join(r["errors"])
    n = {"nx": result["nx"], "nx1": result["nx"] + 1, "nz": result["nz"], "nz1": result["nz"] + 1}
    for words in REFUSALS[scenario]:
        w = words.format(**n)
        assert w in text, f"{scenario}: the logged reason does not say {w!r}: {text!r}"
    if "after" in r:
        assert r["after"] == 0, f"{scenario}: the correct call after the refused one failed ({r['after']})"


def test_a_nan_state_is_refused_by_name_and_changes_nothing(result):
    if result["nx"] == 0:
        pytest.skip("no continuous states")
    r = result["state_nan"]
    assert r["status"] == FMI2_ERROR
    assert any("is not a finite number" in e and "= NaN" in e for e in r["errors"]), r["errors"]
    # The message names a state (one of the variables), not an index.
    named = [e for e in r["errors"] if any(f"'{n}' = NaN" in e for n in result["names"])]
    assert named, r["errors"]
    assert r["after"] == 0 and r["kept"], "the refused states were taken"


def test_the_instance_works_after_the_misuse(result):
    assert result["works_after"] == 0


if __name__ == "__main__":
    print(MARK + json.dumps(child(Path(sys.argv[1]))), flush=True)
