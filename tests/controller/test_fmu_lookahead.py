"""The output-delay compensation in C (controller_fmu_src/lookahead.c) through ctypes
(tests/helpers/cmaths.py): the state at t_k+1 predicted from the measurement at t_k and the torque in
flight, with the belt observer's flexible-arm model."""
from __future__ import annotations

import ctypes

import numpy as np
import pytest

import cmaths as cm

TS = 0.006
# the plant's default rigid parameters per joint [M12, Mjj, Mgj, Dj, Fj] (as test_release_maths)
PHI = np.array([[0.05406336, 0.13414549, 4.5031824, 0.05, 0.1],
                [0.05406336, 0.05097109, 1.7446104, 0.05, 0.1]])


@pytest.fixture(scope="module")
def so(tmp_path_factory):
    return cm.build(tmp_path_factory.mktemp("cmaths"))


def gain(so, m):
    g, msg = cm.ObserverGain(), ctypes.create_string_buffer(400)
    assert so.observer_gain(ctypes.byref(m), np.cos(-1.2), TS, 2, ctypes.byref(g), msg, 400), msg.value
    return g


def torques(k):
    """A torque sequence that moves the arm: gravity hold plus a swing."""
    return np.array([4.5 + 3.0 * np.sin(0.2 * k), 1.75 + 1.5 * np.cos(0.15 * k)])


def run(so, model_plant, model_ctl, n=60):
    """The 'plant' is the flexible model itself (model_plant), driven with each sample's torque
    one sample late as a parallel master does; the lookahead (model_ctl) gets the encoders and
    motor rates of every sample. Returns (predicted, true) motor states at t_k+1 per sample."""
    g = gain(so, model_ctl)
    la = cm.Lookahead()
    y0 = cm.doubles([0.0, 0.0, 0.0])
    x = cm.doubles([0.0] * cm.OBS_NX)
    so.observer_start(ctypes.byref(model_plant), 2, y0, cm.doubles([0.0, 0.0]), x)  # static twist
    y0 = cm.doubles([x[0], x[2], 0.0])
    tau_prev = torques(-1)
    so.lookahead_start(ctypes.byref(la), cm.doubles(tau_prev))
    pred, true = [], []
    for k in range(n):
        y = cm.doubles([x[0], x[2], 0.0])
        w = cm.doubles([x[3], x[5]])
        q_next, w_next = cm.doubles([0, 0]), cm.doubles([0, 0])
        assert so.lookahead_predict(ctypes.byref(model_ctl), ctypes.byref(g), TS, ctypes.byref(la),
                                    y, w, q_next, w_next)
        # the plant moves over [t_k, t_k+1) with the torque in flight (the previous output)
        assert so.flex_propagate(ctypes.byref(model_plant), x, cm.doubles(tau_prev), TS, None)
        pred.append([q_next[0], q_next[1], w_next[0], w_next[1]])
        true.append([x[0], x[2], x[3], x[5]])
        tau_prev = torques(k)
        so.lookahead_commit(ctypes.byref(la), cm.doubles(tau_prev))
    return np.array(pred), np.array(true)


def test_the_prediction_is_exact_on_its_own_model(so):
    """Plant = the controller's model, started at its static equilibrium: the observer's prior is
    the truth at every sample (zero innovation), so the motor-side state predicted for t_k+1
    equals the plant's there to rounding (the same RK4 on the same numbers: 1e-12)."""
    m = cm.flex_model(PHI)
    pred, true = run(so, m, m)
    assert np.max(np.abs(true[:, 2])) > 1.0             # the arm really moves (rad/s)
    assert np.max(np.abs(pred - true)) <= 1e-12


def test_a_softer_belt_than_modelled_is_tracked_by_the_observer(so):
    """Plant belt 320 N m/rad, model 400 (20 % stiffer): the bias torques and the correction keep
    the predicted motor angles within 1 mrad of the truth over 60 samples (measured 0.8 mrad; one
    sample of the motion moves the rotor by up to 0.06 rad); the rates' error, up to 0.3 rad/s
    while the belt mode rings (measured 0.23), decays below 0.05 rad/s over the last 20."""
    plant, ctl = cm.flex_model(PHI, k_belt=320.0), cm.flex_model(PHI)
    pred, true = run(so, plant, ctl)
    err = np.abs(pred - true)
    assert np.max(err[:, :2]) <= 1e-3 and np.max(err[:, 2:]) <= 0.3
    assert np.max(err[-20:, 2:]) <= 0.05
    assert np.max(err[:, :2]) > 1e-9                     # the model error shows


def test_a_model_that_cannot_propagate_gives_the_measurement_and_restarts(so):
    """A rotor inertia above the M22 estimate makes the link mass matrix indefinite: the
    prediction returns 0, passes the measurement through and restarts the observer."""
    bad = cm.flex_model(PHI, J_rotor=0.06)
    good = cm.flex_model(PHI)
    g = gain(so, good)
    la = cm.Lookahead()
    so.lookahead_start(ctypes.byref(la), cm.doubles([4.5, 1.75]))
    q_next, w_next = cm.doubles([0, 0]), cm.doubles([0, 0])
    ok = so.lookahead_predict(ctypes.byref(bad), ctypes.byref(g), TS, ctypes.byref(la),
                              cm.doubles([0.1, 0.2, 0.0]), cm.doubles([1.0, 2.0]), q_next, w_next)
    assert ok == 0 and list(q_next) == [0.1, 0.2] and list(w_next) == [1.0, 2.0]
    assert la.started == 0 and all(v == 0.0 for v in la.x)


def test_output_delay_outside_0_1_is_refused_naming_it(fmu_file):
    """setInteger(output_delay = 2) is an error whose message names the parameter, the value and
    the allowed range; the instance stays usable (a valid value is taken afterwards)."""
    from cosim.controller_fmu import ControllerError, ControllerFMU
    from cosim.scenario import load_scenario
    params = load_scenario().controller_parameters({"mode": 2})
    with ControllerFMU(fmu_file) as ctl:
        with pytest.raises(ControllerError) as e:
            ctl.start_throw({**params, "output_delay": 2}, (0.0, 0.0, 0.0, 0.0))
        text = str(e.value)
        assert "Parameter output_delay = 2 is out of range: it must be >= 0 and <= 1" in text
        ctl.start_throw({**params, "output_delay": 1}, (0.0, 0.0, 0.0, 0.0))
        assert ctl.get(["output_delay"]) == [1]
