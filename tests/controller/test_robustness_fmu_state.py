"""FMU state (canGetAndSetFMUstate, canSerializeFMUstate), FMI 2 and FMI 3: rolling back to a
state saved at any sample of a throw reproduces the same future outputs bit for bit, and a
serialized state restored in a new instance does too. The inputs are those of a recorded
co-simulated throw (paper scenario, mode 2), so the rollback crosses the adaptation, the
release-time window and the release edge."""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from cosim.fmus import build_fmu
from cosim.controller_fmu import ControllerFMU


@pytest.fixture(scope="module")
def recorded(recorded_throw):
    """Parameters and per-sample inputs of one fmpy co-simulated throw (tests/conftest.py)."""
    return recorded_throw.params, recorded_throw.inputs


def recorded_release(recorded):
    """The release output of the recorded throw, per sample."""
    params, inputs = recorded
    with ControllerFMU(build_fmu()) as ctl:
        ctl.start_throw(params, inputs[0])
        out = []
        for k in range(len(inputs)):
            out.append(ctl.sample(k * ctl.Ts, inputs[k])[2])
    return out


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


# --- edited serialized states ---------------------------------------------------------------

LAYOUT_DRIVER = r"""
#include <stddef.h>
#include <stdio.h>
#include "model.h"
#define F(name, field) printf("%s %lu %lu\n", name, (unsigned long)offsetof(ModelData, field), \
                              (unsigned long)sizeof(((ModelData *)0)->field));
int main(void) {
    printf("sizeof %lu 0\n", (unsigned long)sizeof(ModelData));
    F("state", state) F("n", n) F("time", time) F("n_mod_after", n_mod_after) F("Ts", Ts)
    F("released", released) F("k_release", k_release) F("t_release", t_release)
    F("phi", phi[0][1]) F("plan.t_r", plan.t_r) F("k_r", k_r) F("sat_count", sat_count)
    F("tau", ctl.tau[0]) F("plan_ok", plan_ok) F("t_t_plan", t_t_plan) F("mode", mode)
    F("tau_plan_max", tau_plan_max[1]) F("theta1_m", q_m[0]) F("window_logged", window_logged)
    F("release_delay", release_delay) F("obs_on", obs_on) F("obs_x", obs_x[4])
    F("obs_gain", obs_gain.K[1][1]) F("obs_traj.n", obs_traj.n) F("obs_traj.x", obs_traj.x[1][4])
    F("q_obs", q_obs[1]) F("obs_phi", obs_phi[1][1]) F("obs_fallback", obs_fallback)
    F("obs_nis", obs_nis)
    return 0;
}
"""
HEADER = 8  # the serialized state: uint32 magic, uint32 size, then ModelData


@pytest.fixture(scope="module")
def layout(tmp_path_factory):
    """Offsets and sizes of ModelData fields, from the C compiler (generated headers)."""
    import shutil
    import subprocess
    from cosim.fmus import builder
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    d = tmp_path_factory.mktemp("layout")
    b = builder()
    b.generate(d / "gen")
    (d / "layout.c").write_text(LAYOUT_DRIVER)
    incs = [a for p in b.include_dirs(d / "gen") for a in ("-I", str(p))]
    subprocess.run([cc, "-std=c99", *incs, "-o", str(d / "layout"), str(d / "layout.c")], check=True)
    out = subprocess.run([str(d / "layout")], capture_output=True, text=True, check=True).stdout
    return {name: (int(off), int(size)) for name, off, size in (line.split() for line in out.splitlines())}


# field, C format of the edit (struct module), edited value, words the refusal must contain
EDITS = [
    ("n_mod_after", "i", 2**31 - 1, "n_mod_after"),           # made doStep scan without end
    ("state", "i", 0, "field state"),                          # locked the instance for good
    ("state", "i", 1 << 2, "plan_ok"),                         # initialization mode with a plan
    ("n", "q", -5, "field n"),
    ("n", "q", 2**62, "field n"),
    ("time", "d", math.nan, "field time"),
    ("time", "d", 1e6, "field time"),
    ("Ts", "d", -0.006, "parameter Ts"),
    ("mode", "i", 7, "parameter mode"),
    ("released", "i", 7, "released"),
    ("phi", "d", math.nan, "phi[0][1]"),
    ("plan.t_r", "d", 0.5, "plan"),
    ("k_r", "i", 60, "k_r"),
    ("sat_count", "i", -1, "sat_count"),
    ("tau", "d", 1e9, "ctl.tau[0]"),
    ("plan_ok", "i", 0, "plan_ok"),
    ("t_t_plan", "d", 0.9, "t_t_plan"),
    ("tau_plan_max", "d", 0.0, "tau_plan_max"),
    ("theta1_m", "d", math.inf, "input theta1_m"),
    ("window_logged", "i", 3, "window_logged"),
    ("release_delay", "d", 0.001, "release_delay"),           # a delay before the release
    ("obs_on", "i", 2, "obs_on"),
    ("obs_x", "d", math.inf, "obs_x[4]"),
    ("obs_gain", "d", 0.5, "obs_gain"),                        # not the gain of the parameters
    ("obs_traj.n", "i", 40, "obs_traj"),                      # more substeps than the array holds
    ("obs_traj.x", "d", math.nan, "obs_traj"),
    ("q_obs", "d", math.nan, "q_obs[1]"),
    ("obs_phi", "d", 0.5, "obs_phi"),                          # not the observer's rigid model
    ("obs_fallback", "i", 1, "obs_phi"),                       # a fallback the parameters do not give
    ("obs_fallback", "i", 2, "obs_fallback"),
    ("obs_nis", "d", -1.0, "obs_nis"),
    ("obs_nis", "d", math.nan, "obs_nis"),
]
AFTER_RELEASE = [("k_release", "q", 3, "k_release"), ("t_release", "d", 0.25, "t_release"),
                 ("released", "i", 0, "released"), ("release_delay", "d", 0.0065, "release_delay")]


def _edited(blob: bytes, layout: dict, field: str, fmt: str, value) -> bytes:
    import struct
    off, size = layout[field]
    assert struct.calcsize(fmt) == size, field
    out = bytearray(blob)
    struct.pack_into(fmt, out, HEADER + off, value)
    return bytes(out)


@pytest.mark.parametrize("version", [2, 3])
def test_edited_fields_of_a_serialized_state_are_refused_naming_the_field(recorded, layout, version):
    """Single fields of a serialized state (in the window, before the release sample, and after
    the release) edited
    with size and magic intact: deserialization refuses each with a message naming the field; the
    instance is unchanged and the unedited state restores and replays bit for bit."""
    params, inputs = recorded
    released = np.asarray(recorded_release(recorded))
    k_pre = int(np.flatnonzero(released)[0])     # the state before the release sample runs
    assert k_pre > 40
    with ControllerFMU(build_fmu(fmi_version=version)) as ctl:
        st = States(ctl)
        ctl.start_throw(params, inputs[0])
        blobs, reference = {}, np.empty((len(inputs), len(ctl.output_names)))
        for k in range(len(inputs)):
            if k in (k_pre, 100):
                s = st.get()
                blobs[k] = bytes(st.serialize(s))
                st.free(s)
            ctl.sample(k * ctl.Ts, inputs[k])
            ctl.outputs(into=reference[k])
        assert len(blobs[k_pre]) == HEADER + layout["sizeof"][0]
        assert reference[:, ctl.output_names.index("release")][100]  # released by sample 100
        for k, edits in ((k_pre, EDITS), (100, AFTER_RELEASE)):
            for field, fmt, value, words in edits:
                n0 = len(ctl.messages)
                with pytest.raises(FMICallException):
                    st.deserialize(_edited(blobs[k], layout, field, fmt, value))
                log = " ".join(ctl.messages[n0:])
                assert words in log and "inconsistent" in log, (field, value, log)
        for k, blob in blobs.items():      # the originals still restore and replay exactly
            s = st.deserialize(blob)
            st.set(s)
            st.free(s)
            assert np.array_equal(_replay(ctl, inputs, k), reference[k:]), k


def test_an_edited_state_in_memory_is_refused_by_set_fmu_state(recorded, layout):
    """fmi2SetFMUstate checks the state too (the host holds the pointer): an edit of the window
    length in the state's memory is refused naming it, the instance keeps its own state."""
    import ctypes
    import struct
    params, inputs = recorded
    with ControllerFMU(build_fmu()) as ctl:
        ctl.start_throw(params, inputs[0])
        for k in range(50):
            ctl.sample(k * ctl.Ts, inputs[k])
        before = ctl.get(["n_mod_after"])
        state = ctl.slave.getFMUstate()
        off, _ = layout["n_mod_after"]
        ctypes.memmove(state.value + HEADER + off, struct.pack("i", 100000), 4)
        n0 = len(ctl.messages)
        with pytest.raises(FMICallException):
            ctl.slave.setFMUstate(state)
        assert "n_mod_after" in " ".join(ctl.messages[n0:])
        assert ctl.get(["n_mod_after"]) == before
        ctl.slave.freeFMUstate(state)
        ctl.sample(50 * ctl.Ts, inputs[50])   # still stepping from where it was
