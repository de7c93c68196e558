"""Shared fixtures and helpers of the Python tests.

The tests run the packaged FMUs in dist/ (`make fmus` writes them) through two
independent masters: fmpy and libcosim (libcosimpy). Test modules use the plain
functions directly (pytest puts tests/ on sys.path):

    from conftest import fmu_file, simulate_fmpy, simulate_libcosim, instantiate_slave

To read an FMU's log messages use `instantiate_slave` / `LogCapture` (see the
note above `_LOG_SINK`): a logger callback of your own, passed to fmpy, can
crash a later test once it is garbage collected.

Fixtures: `repo_root`, `dist_dir`, `fmu` (a function unit -> path), and the
parameter `dist_fmu`: any test that takes an argument named `dist_fmu` runs once
for every dist/*.fmu (collection fails, loudly, when dist/ holds none).
"""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
import tempfile
from ctypes import byref
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
# FMU_DIST points the tests at another folder of packaged FMUs (default: the repo's dist/).
DIST = Path(os.environ.get("FMU_DIST", REPO_ROOT / "dist")).resolve()
TESTS = Path(__file__).resolve().parent

NO_FMUS = f"no FMU in {DIST}: build them first with `make fmus` (or `cargo run --release -p fmu-pack -- --out dist`)"


def pytest_configure(config):
    config.addinivalue_line("markers", "long: minutes long; `make test` leaves it out, `make test-long` runs it")


# ---------------------------------------------------------------- locating FMUs


def dist_fmus() -> list[Path]:
    """Every dist/*.fmu, sorted by name."""
    return sorted(DIST.glob("*.fmu"))


def fmu_file(unit: str) -> Path:
    """dist/<unit>.fmu; fails the calling test with a clear message when it is missing."""
    path = DIST / f"{unit}.fmu"
    if not path.is_file():
        have = ", ".join(p.stem for p in dist_fmus()) or "none"
        pytest.fail(
            f"{path} is missing (dist/ has: {have}); build it with "
            f"`cargo run --release -p fmu-pack -- {unit} --out dist` or `make fmus`",
            pytrace=False,
        )
    return path


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    if "dist_fmu" in metafunc.fixturenames:
        fmus = dist_fmus()
        if not fmus:
            raise pytest.UsageError(NO_FMUS)
        metafunc.parametrize("dist_fmu", fmus, ids=[p.stem for p in fmus])


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def dist_dir() -> Path:
    if not dist_fmus():
        pytest.fail(NO_FMUS, pytrace=False)
    return DIST


@pytest.fixture
def fmu() -> Callable[[str], Path]:
    """fmu('road') -> Path of dist/road.fmu (fails the test when missing)."""
    return fmu_file


# ---------------------------------------------------------------- model descriptions


def model_description(path: Path):
    from fmpy import read_model_description

    return read_model_description(str(path))


def variables(path: Path, causality: str | None = None) -> list:
    """The ScalarVariables of an FMU (fmpy objects), optionally of one causality."""
    return [v for v in model_description(path).modelVariables if causality is None or v.causality == causality]


def output_names(path: Path) -> list[str]:
    return [v.name for v in variables(path, "output")]


def enum_value(path: Path, variable: str, item: str) -> int:
    """The integer value of item `item` of the mode switch `variable` (e.g. road's profile 'chirp')."""
    from modes import mode_items

    items = mode_items(path, variable)
    if item not in items:
        raise KeyError(f"{variable} has no item {item!r}: {list(items)}")
    return items[item]


def default_experiment(path: Path) -> tuple[float, float]:
    """(stepSize, stopTime) of the DefaultExperiment, with fmpy's fallbacks."""
    md = model_description(path)
    ex = md.defaultExperiment
    step = float(ex.stepSize) if ex is not None and ex.stepSize is not None else 1e-3
    stop = float(ex.stopTime) if ex is not None and ex.stopTime is not None else 1.0
    return step, stop


# ---------------------------------------------------------------- fmpy


def simulate_fmpy(
    path: Path,
    step: float | None = None,
    stop_time: float | None = None,
    start_values: dict | None = None,
    output: list[str] | None = None,
    **kwargs,
) -> np.ndarray:
    """fmpy.simulate_fmu in Co-Simulation with communication step `step`.

    None for step / stop_time means the DefaultExperiment's. Returns fmpy's
    structured array (field 'time' and one per recorded variable; outputs by default).

    The master's tolerance (fmi2SetupExperiment) overrides a unit's `rel_tol`,
    and fmpy always passes one (the DefaultExperiment's): so when `rel_tol` is
    among the start values, it is passed as the master's tolerance too.
    """
    from fmpy import simulate_fmu

    start_values = dict(start_values or {})
    if "rel_tol" in start_values and "relative_tolerance" not in kwargs:
        kwargs["relative_tolerance"] = float(start_values["rel_tol"])
    return simulate_fmu(
        str(path),
        fmi_type="CoSimulation",
        stop_time=stop_time,
        output_interval=step,
        start_values=start_values,
        output=output,
        **kwargs,
    )


# fmpy 0.3.32's logger proxy (fmpy.logging.addLoggerProxy, which formats the
# FMU's printf-style message in C) keeps ONE process-wide target: the Python
# logger of the last callbacks struct it was given receives the messages of
# every instance, including those instantiated with fmpy's default callbacks.
# A capture that is garbage collected leaves that target dangling, and the next
# message logged by any FMU crashes the process. So: one logger, created once
# and never freed, writing into _LOG_SINK; captures filter it by instance name.
_LOG_SINK: list[tuple[str, int, str, str]] = []
_LOG_STATE: dict = {}
_INSTANCE_COUNTER = [0]


def _shared_callbacks():
    """The process-wide fmi2CallbackFunctions, re-pointed at _LOG_SINK on every call."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )
    from fmpy.logging import addLoggerProxy

    if not _LOG_STATE:

        def logger(env, instance, status, category, message):
            d = lambda b: (b or b"").decode(errors="replace")  # noqa: E731
            _LOG_SINK.append((d(instance), int(status), d(category), d(message)))

        cb = fmi2CallbackFunctions()
        _LOG_STATE["python_logger"] = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        _LOG_STATE["callbacks"] = cb
    cb = _LOG_STATE["callbacks"]
    # addLoggerProxy stores cb.logger as its target and replaces it with the proxy:
    # restore the Python logger first, or the proxy would become its own target.
    cb.logger = _LOG_STATE["python_logger"]
    addLoggerProxy(byref(cb))
    return cb


def unique_instance_name(prefix: str = "unit") -> str:
    _INSTANCE_COUNTER[0] += 1
    return f"{prefix}-{_INSTANCE_COUNTER[0]}"


class LogCapture:
    """The FMU log messages of one instance name, from the moment of creation.

    `.callbacks` goes to FMU2Slave.instantiate(callbacks=...); `.messages` is a
    list of (status, category, message), fmpy's proxy having formatted them.
    """

    def __init__(self, instance_name: str) -> None:
        self.instance_name = instance_name
        self.callbacks = _shared_callbacks()
        self._start = len(_LOG_SINK)

    @property
    def messages(self) -> list[tuple[int, str, str]]:
        return [(st, cat, msg) for inst, st, cat, msg in _LOG_SINK[self._start :] if inst == self.instance_name]

    def text(self) -> str:
        return "\n".join(m for _, _, m in self.messages)


# fmpy's extract() unpacks into a tempfile folder it never removes (test_misuse
# alone left 177 of them, 3.4 MB each, in /tmp). extracted() unpacks each call
# into a folder of its own, as extract() does (a fresh copy, its own library),
# under one folder of this test process that is removed when it exits.
_EXTRACT_ROOT: list = []
_EXTRACT_COUNT = itertools.count(1)


def extracted(path: Path) -> str:
    """The FMU at `path` unpacked for fmpy, removed with the test process."""
    from fmpy import extract

    if not _EXTRACT_ROOT:
        _EXTRACT_ROOT.append(tempfile.TemporaryDirectory(prefix="fmpy-extracted-"))
    return extract(str(path), unzipdir=os.path.join(_EXTRACT_ROOT[0].name, str(next(_EXTRACT_COUNT))))


def instantiate_slave(path: Path, guid: str | None = None, instance_name: str | None = None, capture: LogCapture | None = None):
    """Extract `path` and instantiate it with fmpy's low-level FMU2Slave.

    Returns (slave, model_description, capture): the capture holds the
    instance's log messages (also when instantiation fails: pass your own
    `capture` to read them after the exception). `guid` overrides the model
    description's (to test a wrong one). The caller frees the instance.
    """
    from fmpy.fmi2 import FMU2Slave

    md = model_description(path)
    if capture is None:
        capture = LogCapture(instance_name or unique_instance_name(md.modelName))
    slave = FMU2Slave(
        guid=md.guid if guid is None else guid,
        unzipDirectory=extracted(path),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=capture.instance_name,
    )
    slave.instantiate(callbacks=capture.callbacks)
    return slave, md, capture


# ---------------------------------------------------------------- libcosim


def simulate_libcosim(
    path: Path,
    step: float | None = None,
    stop_time: float | None = None,
    start_values: dict | None = None,
) -> dict[str, np.ndarray]:
    """Run `path` alone in libcosim at fixed step `step` up to `stop_time`.

    Returns {'time': s, 'time_ns': ns, 'step': step numbers, <output>: values}
    for every output (Real and Integer from t = 0; Booleans as 0/1 with NaN at
    t = 0, which libcosim does not expose). Start values are set by name
    through libcosim's initial values (FMI Enumerations cannot be: libcosim
    0.0.6 ignores them; the units' mode switches are Integers for that). Runs in a subprocess (see libcosim_run.py); a failure
    raises RuntimeError with the child's stderr.
    """
    d_step, d_stop = default_experiment(path)
    step = d_step if step is None else step
    stop_time = d_stop if stop_time is None else stop_time
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "result.npz"
        proc = subprocess.run(
            [sys.executable, str(TESTS / "libcosim_run.py"), str(path), repr(step), repr(stop_time), json.dumps(start_values or {}), str(out)],
            capture_output=True,
            text=True,
        )
        if proc.returncode != 0 or not out.is_file():
            raise RuntimeError(f"libcosim run of {path.name} failed (exit {proc.returncode}):\n{proc.stderr[-4000:]}")
        with np.load(out) as data:
            return {k: data[k] for k in data.files}
