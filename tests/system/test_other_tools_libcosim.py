"""The controller FMU in a second importer: the Open Simulation Platform's libcosim (libcosimpy).

A throw is co-simulated once with fmpy (cosim.master.run_throw, FMI 2 FMU, paper scenario, mode 2);
its recorded controller inputs are then replayed into the same FMU run by libcosim at 6 ms, and
every output of every sample is compared with fmpy's.

Alignment (libcosim's step semantics): a value set through the override manipulator before
`execution.step()` is written to the FMU (fmi2SetReal) before that step's fmi2DoStep, and the
last-value observer reads the outputs after it. So "override inputs(k); step(); observe" is
exactly the master's "setReal(inputs(k)); doStep(t_k, Ts); getReal" of sample k. Initial values
(parameters, and the inputs of sample 0 as in ControllerFMU.start_throw) are applied before
exitInitializationMode, which libcosim calls at the first step. The test checks the alignment
explicitly: e1 observed at step k equals qd1(k) - theta1_m(k) of the input set before that step.
libcosim 0.0.6 (inside libcosimpy 0.0.6) loads FMI 1/2 FMUs only; see docs/other-tools.md.
"""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("libcosimpy")

from libcosimpy.CosimEnums import CosimVariableType  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimManipulator import CosimManipulator  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402
from libcosimpy.CosimSlave import CosimLocalSlave  # noqa: E402

from cosim.fmus import build_fmu  # noqa: E402
from cosim.controller_fmu import INPUTS  # noqa: E402

STEP_NS = 6_000_000  # 6 ms; libcosim counts time in integer nanoseconds


@pytest.fixture(scope="module")
def recorded(recorded_throw):
    """One fmpy co-simulated throw (tests/conftest.py): parameters, inputs and outputs per sample."""
    r = recorded_throw
    return r.params, r.inputs, r.names, r.types, r.outputs, r.result


def _run_libcosim(params, inputs, names, types):
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_step_size(STEP_NS)
    slave = execution.add_local_slave(CosimLocalSlave(fmu_path=str(build_fmu()), instance_name="controller"))
    assert slave >= 0
    ref = {v.name.decode(): v for v in execution.slave_variables(slave)}
    for name, value in params.items():
        v = ref[name]
        ok = (execution.real_initial_value(slave, v.reference, float(value)) if v.type == CosimVariableType.REAL.value
              else execution.integer_initial_value(slave, v.reference, int(value)))
        assert ok, name
    in_vr = [ref[n].reference for n in INPUTS]
    for vr, u in zip(in_vr, inputs[0]):
        assert execution.real_initial_value(slave, vr, float(u))
    override = CosimManipulator.create_override()
    observer = CosimObserver.create_last_value()
    assert execution.add_manipulator(override) and execution.add_observer(observer)
    real = [ref[n].reference for n in names if types[n] == "Real"]
    ints = [ref[n].reference for n in names if types[n] == "Integer"]
    bools = [ref[n].reference for n in names if types[n] == "Boolean"]
    rows, times = [], []
    for u in inputs:
        assert override.slave_real_values(slave, in_vr, [float(x) for x in u])
        assert execution.step()
        rows.append(observer.last_real_values(slave, real) + observer.last_integer_values(slave, ints)
                    + [float(b) for b in observer.last_boolean_values(slave, bools)])
        times.append(execution.status().current_time)
    return np.array(rows, dtype=float), np.array(times)


def test_libcosim_outputs_equal_fmpy_outputs_sample_by_sample(recorded):
    """All 32 outputs at all samples of the throw agree to 1e-12 (in fact bit for bit: the same
    binary sees the same inputs in the same order)."""
    params, inputs, names, types, fmpy_out, _ = recorded
    out, times = _run_libcosim(params, inputs, names, types)
    assert out.shape == fmpy_out.shape and out.shape[0] > 100
    assert np.all(np.isfinite(out))
    assert np.max(np.abs(out - fmpy_out)) <= 1e-12
    assert np.array_equal(out, fmpy_out)
    # the execution clock after step k is (k + 1) * 6 ms
    assert np.array_equal(times, STEP_NS * np.arange(1, len(inputs) + 1))


def test_libcosim_applies_overridden_inputs_in_the_same_step(recorded):
    """e1 = qd1 - theta1_m uses the theta1_m set before that very step (no extra sample of delay);
    so does e2_dot = qd2_dot - w2 with the robust law's rate w2 = (1 - b) omega2_m(k) + b
    omega2_m(k-1) (adapt_rate_blend b; omega2_m(0) in the first sample); the release edge falls
    on the same sample as in fmpy's run, with the same release_delay after it (the command
    instant of the master's trace)."""
    params, inputs, names, types, fmpy_out, result = recorded
    out, _ = _run_libcosim(params, inputs, names, types)
    col = {n: out[:, i] for i, n in enumerate(names)}
    assert np.array_equal(col["e1"], col["qd1"] - inputs[:, 0])
    b = params.get("adapt_rate_blend", 0.25)
    w2 = inputs[:, 3].copy()
    w2[1:] = (1.0 - b) * inputs[1:, 3] + b * inputs[:-1, 3]
    assert np.array_equal(col["e2_dot"], col["qd2_dot"] - w2)
    assert not np.array_equal(w2, inputs[:, 3])
    k_release = int(np.argmax(col["release"] > 0.5))
    assert k_release * 0.006 + col["release_delay"][k_release] == pytest.approx(result.release_time, abs=1e-12)
