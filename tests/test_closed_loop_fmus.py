"""The closed loop of the two FMUs (controller + plant FMU) stepped by fmpy (tests/two_fmus.py):
in Gauss-Seidel order it is our master's throw; in Jacobi order (the order of the SSP masters)
the torque reaches the plant one sample late and the paper's controller fails, unless its
output_delay = 1 compensates for the delay. The controller is the paper's (preset "paper",
the SSP's, cosim.ssp.PRESET)."""
import dataclasses

import numpy as np
import pytest

import cosim
from cosim.master import INPUTS
from cosim.ssp import build_plant, paper_parameters
from two_fmus import run_loop


@pytest.fixture(scope="module")
def fmus(fmu_file):
    return fmu_file, build_plant()


@pytest.fixture(scope="module")
def params():
    return paper_parameters()


def test_gauss_seidel_loop_of_both_fmus_equals_cosim_throw_in_every_sample(fmus, params):
    """Controller and plant FMU in the master's order give the throw of cosim.simulate_throw
    (controller FMU + ArmPlant in cosim.master): every controller output and input of every
    sample and the target error agree to 1e-12 (the same code sees the same numbers; measured:
    identical)."""
    ctl, arm = params
    loop = run_loop(*fmus, ctl, arm, "gauss-seidel")
    ref = cosim.simulate_throw(controller="paper")
    assert loop.controller.shape[0] == ref.data.shape[0] > 100
    for i, name in enumerate(loop.controller_names):
        assert np.max(np.abs(loop.controller[:, i] - ref.column(name))) <= 1e-12, name
    sensors = np.column_stack([ref.column(n) for n in INPUTS])
    assert np.max(np.abs(loop.inputs - sensors)) <= 1e-12
    assert loop.hit and ref.flight["status"] == "hit"
    assert abs(loop.target_error - ref.target_error) <= 1e-12
    assert loop.saturated_samples == ref.saturated_samples == 0


def test_jacobi_loop_applies_the_torque_one_sample_late_and_the_paper_controller_misses(
        fmus, params):
    """Jacobi order: the plant applies at sample k the controller's torque of sample k-1. With
    that delay the paper's controller (output_delay = 0: no compensation) goes unstable: KD2 acts on the
    0.01 kg m^2 rotor behind the belt, KD2 / J = 100 1/s against 6 ms of delay. Measured: 225
    saturated samples, elbow error up to 13.5 rad, the object lands; the Gauss-Seidel loop has 0
    saturated samples and hits within 6 mm. Bounds: at least 100 saturated samples, no hit."""
    ctl, arm = params
    loop = run_loop(*fmus, ctl, arm, "jacobi")
    tau = np.column_stack([loop.ctl("tau1"), loop.ctl("tau2")])
    assert np.array_equal(loop.applied[1:, :2], tau[:-1])
    assert not loop.hit
    assert loop.arm("flight_status")[-1] in (3, 4)            # landed or away
    assert loop.saturated_samples >= 100
    assert np.max(np.abs(loop.ctl("e2"))) > 1.0


def test_jacobi_loop_with_output_delay_1_hits_within_2_cm_of_the_gauss_seidel_throw(fmus, params):
    """output_delay = 1 in the Jacobi loop: the controller computes sample k+1's law from the state
    it predicts for t_k+1, so its output arrives when it is meant for. Measured: 0 saturated
    samples, release at the planned 0.306 s as in the Gauss-Seidel throw, e = -0.0160 m against
    -0.0052 m (the cost of predicting: 1.1 cm). Bounds: no saturation, |e - e_GS| <= 2 cm."""
    ctl, arm = params
    gs = run_loop(*fmus, ctl, arm, "gauss-seidel")
    jac = run_loop(*fmus, {**ctl, "output_delay": 1}, arm, "jacobi")
    assert jac.hit and jac.saturated_samples == 0
    assert jac.ctl("t_release")[-1] == gs.ctl("t_release")[-1]
    assert abs(jac.target_error - gs.target_error) <= 0.02


def test_output_delay_1_in_a_gauss_seidel_loop_applies_each_output_a_sample_early(fmus, params):
    """The parameter must match the master: with output_delay = 1 under Gauss-Seidel the law of
    sample k+1 acts over [t_k, t_k+1), one sample early. Measured: 124 saturated samples, the
    object lands. Bounds: at least 50 saturated, no hit within 0.3 m."""
    ctl, arm = params
    loop = run_loop(*fmus, {**ctl, "output_delay": 1}, arm, "gauss-seidel")
    assert loop.saturated_samples >= 50
    assert not loop.hit or abs(loop.target_error) > 0.3


def test_jacobi_with_output_delay_1_over_the_ten_disturbed_throws(fmus, params):
    """The paper experiment's ten disturbance realisations (seed 1: friction, payload, latency,
    2^17-count encoders with noise), each a fresh throw from the paper's initial estimates, in
    the Gauss-Seidel loop and in the compensated Jacobi loop. Measured: no saturated sample in
    either; 8 of 10 compensated throws release at the same sample and hit within 1.6 cm of the
    Gauss-Seidel throw; in 2 the release-time modification, fed with the predicted state, picks
    an earlier sample (1 and 3 samples: -5.4 and -17.6 cm); mean |e - e_GS| 3.1 cm. Bounds: no
    saturation, all hit, at least 7 of 10 within 2 cm."""
    from cosim.scenario import load_scenario
    ctl, _ = params
    sc = load_scenario()
    near, n_sat = 0, 0
    for i in range(10):
        cfg = sc.disturbance.sample(np.random.default_rng([sc.experiment.seed, i])).apply(sc.plant)
        arm = {**dataclasses.asdict(cfg), "theta1_0": 0.0, "theta2_0": 0.0}
        gs = run_loop(*fmus, ctl, arm, "gauss-seidel")
        jac = run_loop(*fmus, {**ctl, "output_delay": 1}, arm, "jacobi")
        assert gs.hit and jac.hit, i
        n_sat += gs.saturated_samples + jac.saturated_samples
        near += abs(jac.target_error - gs.target_error) <= 0.02
    assert n_sat == 0
    assert near >= 7
