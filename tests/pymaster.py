"""A Python co-simulation master over fmpy that implements the Jacobi
algorithm exactly as harness/master/src/lib.rs documents it: the second master
the harness is checked against (tests/test_harness.py) and timed against
(scripts/bench.py)."""

import shutil
import time
import tomllib
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from modes import mode_items


class Node:
    """One FMU in the Python master, with the same bookkeeping as master.rs."""

    def __init__(self, name, fmu_path):
        self.name = name
        self.path = fmu_path
        self.md = read_model_description(str(fmu_path))
        self.dir = extract(str(fmu_path))
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.can_interpolate = bool(self.md.coSimulation.canInterpolateInputs)
        self.inputs = []   # (vr, type, source slot)
        self.outputs = []  # (vr, type, slot)
        self.prev = []
        self.buf = []

    def deps(self):
        """Inputs each output depends on directly (value references)."""
        inputs = [v for v in self.md.modelVariables if v.causality == "input"]
        out = {}
        for u in self.md.outputs:
            if u.dependencies is None:
                out[u.variable.valueReference] = [v.valueReference for v in inputs]
            else:
                out[u.variable.valueReference] = [d.valueReference for d in u.dependencies if d.causality == "input"]
        return out

    def set(self, vr, ty, value):
        if ty == "Real":
            self.fmu.setReal([vr], [value])
        elif ty in ("Integer", "Enumeration"):
            self.fmu.setInteger([vr], [int(value)])
        elif ty == "Boolean":
            self.fmu.setBoolean([vr], [bool(value)])

    def get(self, vr, ty):
        if ty == "Real":
            return self.fmu.getReal([vr])[0]
        if ty in ("Integer", "Enumeration"):
            return self.fmu.getInteger([vr])[0]
        return self.fmu.getBoolean([vr])[0]

    def exchange_in(self, signals):
        reals_vr, reals = [], []
        for vr, ty, slot in self.inputs:
            if ty == "Real":
                reals_vr.append(vr)
                reals.append(signals[slot])
        if reals_vr:
            self.fmu.setReal(reals_vr, reals)
        self.buf = reals
        for vr, ty, slot in self.inputs:
            if ty != "Real":
                self.set(vr, ty, signals[slot])

    def extrapolate(self, h_prev):
        real_vrs = [vr for vr, ty, _ in self.inputs if ty == "Real"]
        if not real_vrs or not self.can_interpolate or h_prev <= 0:
            return
        # Only continuous-time signals get a slope (master.rs: real_in_continuous).
        slopes = [(b - p) / h_prev if c else 0.0 for b, p, c in zip(self.buf, self.prev, self.continuous)]
        self.fmu.setRealInputDerivatives(real_vrs, [1] * len(real_vrs), slopes)

    def publish(self, signals):
        for vr, ty, slot in self.outputs:
            signals[slot] = self.get(vr, ty)


def python_jacobi(scenario_path, stop, step, order, timing=None):
    """Runs a scenario with the Jacobi algorithm of master.rs, through fmpy.
    `timing`, a dict, receives the stepping loop's wall time as "loop"."""
    spec = tomllib.loads(Path(scenario_path).read_text())
    base = Path(scenario_path).parent
    names = sorted(spec["instances"])
    nodes = {n: Node(n, base / spec["instances"][n]["fmu"]) for n in names}
    slots = {}
    conns = []
    for text in spec.get("connections", []):
        a, b = [s.strip() for s in text.split("->")]
        (fi, fv), (ti, tv) = a.split(".", 1), b.split(".", 1)
        conns.append((fi, fv, ti, tv))
        slots.setdefault((fi, fv), len(slots))
    for n in names:
        node = nodes[n]
        node.continuous = []
        for fi, fv, ti, tv in conns:
            if ti == n:
                v = node.vars[tv]
                node.inputs.append((v.valueReference, v.type, slots[(fi, fv)]))
                if v.type == "Real":
                    src = nodes[fi].vars[fv]
                    node.continuous.append(v.variability == "continuous" and src.variability == "continuous")
        seen = set()
        for fi, fv, ti, tv in conns:
            if fi == n and fv not in seen:
                seen.add(fv)
                v = node.vars[fv]
                node.outputs.append((v.valueReference, v.type, slots[(fi, fv)]))
        deps = node.deps()
        node.feedthrough = any(vr in d for vr, _, _ in node.inputs for d in deps.values())
    signals = [0.0] * len(slots)

    start = spec["experiment"].get("start", 0.0)
    for n in names:
        node = nodes[n]
        for var in sorted(spec["instances"][n].get("parameters", {})):
            value = spec["instances"][n]["parameters"][var]
            v = node.vars[var]
            if v.type == "Enumeration" and isinstance(value, str):
                value = next(i.value for i in v.declaredType.items if i.name == value)
            elif v.type == "Integer" and isinstance(value, str):
                value = mode_items(node.path, var)[value]
            if v.type == "String":
                node.fmu.setString([v.valueReference], [value])
            else:
                node.set(v.valueReference, v.type, value)
        node.fmu.setupExperiment(startTime=start, stopTime=stop)
        node.fmu.enterInitializationMode()
    for text in spec.get("parameter_connections", []):
        a, b = [s.strip() for s in text.split("->")]
        (fi, fv), (ti, tv) = a.split(".", 1), b.split(".", 1)
        vf, vt = nodes[fi].vars[fv], nodes[ti].vars[tv]
        nodes[ti].set(vt.valueReference, vt.type, nodes[fi].get(vf.valueReference, vf.type))
    for n in order:
        nodes[n].exchange_in(signals)
        nodes[n].publish(signals)
    for n in names:
        nodes[n].fmu.exitInitializationMode()
    for n in order:
        nodes[n].publish(signals)
    feedthrough = [n for n in order if nodes[n].feedthrough]
    for n in feedthrough:
        nodes[n].exchange_in(signals)
        nodes[n].publish(signals)
    for n in names:
        nodes[n].exchange_in(signals)
        nodes[n].prev = list(nodes[n].buf)

    record = spec.get("record", [])
    figures = [f["variable"] for f in spec.get("figures", [])]
    columns = list(record) + [f for f in figures if f not in record]

    def observe():
        row = []
        for c in columns:
            i, var = c.split(".", 1)
            v = nodes[i].vars[var]
            row.append(float(nodes[i].get(v.valueReference, v.type)))
        return row

    times, rows = [start], [observe()]
    started = time.perf_counter()
    extrapolate = spec["experiment"].get("extrapolate_inputs", True)
    t, h_prev, k = start, 0.0, 0
    eps = 1e-12 * max(abs(stop), 1.0)
    while t < stop - eps:
        t_grid = min(start + (k + 1) * step, stop)  # the harness's grid: start + k step
        h = t_grid - t
        for n in names:
            nodes[n].exchange_in(signals)
            if extrapolate:
                nodes[n].extrapolate(h_prev)
        for n in names:
            nodes[n].fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h, noSetFMUStatePriorToCurrentPoint=False)
        for n in names:
            nodes[n].publish(signals)
            nodes[n].prev = list(nodes[n].buf)
        for n in feedthrough:
            nodes[n].exchange_in(signals)
            nodes[n].publish(signals)
        t = t_grid
        k += 1
        h_prev = h
        times.append(t)
        rows.append(observe())
    if timing is not None:
        timing["loop"] = time.perf_counter() - started
    for n in names:
        nodes[n].fmu.terminate()
        nodes[n].fmu.freeInstance()
        shutil.rmtree(nodes[n].dir, ignore_errors=True)
    return columns, np.array(times), np.array(rows)
