"""FMU state (canGetAndSetFMUstate, canSerializeFMUstate), FMI 2 and FMI 3: rolling back to a
state saved at any sample of a throw reproduces the same future outputs bit for bit, and a
serialized state restored in a new instance does too. The inputs are those of a recorded
co-simulated throw (paper scenario, mode 2), so the rollback crosses the adaptation, the
release-time window and the release edge."""
from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from cosim.fmu import build_fmu
from cosim.master import ControllerFMU


@pytest.fixture(scope="module")
def recorded(recorded_throw):
    """Parameters and per-sample inputs of one fmpy co-simulated throw (tests/conftest.py)."""
    return recorded_throw.params, recorded_throw.inputs


class States:
    """get/set/free/serialize/deserialize with the FMI 2 or FMI 3 spelling of fmpy."""

    def __init__(self, ctl: ControllerFMU):
        s, v3 = ctl.slave, ctl.fmi_version == 3
        self.get = s.getFMUState if v3 else s.getFMUstate
        self.set = s.setFMUState if v3 else s.setFMUstate
        self.free = s.freeFMUState if v3 else s.freeFMUstate
        self.serialize = s.serializeFMUState if v3 else s.serializeFMUstate
        self.deserialize = s.deserializeFMUState if v3 else s.deSerializeFMUstate


def _replay(ctl, inputs, k0):
    """Samples k0.. with the recorded inputs; all outputs per sample."""
    out = np.empty((len(inputs) - k0, len(ctl.output_names)))
    for i, k in enumerate(range(k0, len(inputs))):
        ctl.sample(k * ctl.Ts, inputs[k])
        ctl.outputs(into=out[i])
    return out


@pytest.mark.parametrize("version", [2, 3])
def test_rollback_to_any_sample_reproduces_the_future_bit_for_bit(recorded, version):
    params, inputs = recorded
    with ControllerFMU(build_fmu(fmi_version=version)) as ctl:
        st = States(ctl)
        ctl.start_throw(params, inputs[0])
        saved, reference = [], np.empty((len(inputs), len(ctl.output_names)))
        for k in range(len(inputs)):
            saved.append(st.get())
            ctl.sample(k * ctl.Ts, inputs[k])
            ctl.outputs(into=reference[k])
        assert reference[:, ctl.output_names.index("release")].any()
        # roll back to every sample, newest first and then out of order (states stay valid after use)
        order = list(range(len(inputs) - 1, -1, -1)) + [0, len(inputs) // 2, 3, len(inputs) - 1]
        for k in order:
            st.set(saved[k])
            assert np.array_equal(_replay(ctl, inputs, k), reference[k:]), f"rollback to sample {k}"
        for s in saved:
            st.free(s)


@pytest.mark.parametrize("version", [2, 3])
def test_serialized_state_restored_in_a_new_instance_gives_the_same_outputs(recorded, version):
    params, inputs = recorded
    fmu = build_fmu(fmi_version=version)
    with ControllerFMU(fmu, instance_name="a") as a:
        sa = States(a)
        a.start_throw(params, inputs[0])
        blobs, reference = {}, np.empty((len(inputs), len(a.output_names)))
        marks = {0, 1, 17, len(inputs) // 2, len(inputs) - 5}
        for k in range(len(inputs)):
            if k in marks:
                s = sa.get()
                blobs[k] = bytes(sa.serialize(s))
                sa.free(s)
            a.sample(k * a.Ts, inputs[k])
            a.outputs(into=reference[k])
    for k, blob in blobs.items():
        with ControllerFMU(fmu, instance_name="b") as b:   # fresh: instantiated, never initialised
            sb = States(b)
            s = sb.deserialize(blob)
            sb.set(s)
            sb.free(s)
            assert b.get(["Ts"])[0] == 0.006
            assert np.array_equal(_replay(b, inputs, k), reference[k:]), f"state of sample {k}"


@pytest.mark.parametrize("version", [2, 3])
def test_corrupted_serialized_state_is_refused_with_a_message(recorded, version):
    params, inputs = recorded
    with ControllerFMU(build_fmu(fmi_version=version)) as ctl:
        st = States(ctl)
        ctl.start_throw(params, inputs[0])
        s = st.get()
        blob = bytearray(st.serialize(s))
        st.free(s)
        for bad, expected in ((bytes(blob[:-1]), "expected"), (bytes(b"\0" * len(blob)), "not a serialized state")):
            n0 = len(ctl.messages)
            with pytest.raises(FMICallException):
                st.deserialize(bad)
            assert any(expected in m for m in ctl.messages[n0:]), ctl.messages[n0:]
        # still usable afterwards
        ctl.sample(0.0, inputs[0])
