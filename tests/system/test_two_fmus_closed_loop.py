"""The closed loop of the two FMUs (controller + plant FMU) stepped by fmpy (tests/helpers/two_fmus.py):
in Gauss-Seidel order it is our master's throw; in Jacobi order (the order of the SSP masters)
the torque reaches the plant one sample late and the controller fails, unless its
output_delay = 1 compensates for the delay. The controller is the SSP's (cosim.ssp.PRESET, the
project's defaults); the paper's own controller (preset "paper") is in the last test."""
import dataclasses

import numpy as np
import pytest

import cosim
from cosim.controller_fmu import INPUTS
from cosim.ssp import PRESET, build_plant, scenario_parameters
from two_fmus import run_loop


@pytest.fixture(scope="module")
def fmus(fmu_file):
    return fmu_file, build_plant()


@pytest.fixture(scope="module")
def params():
    return scenario_parameters()


def test_gauss_seidel_loop_of_both_fmus_equals_cosim_throw_in_every_sample(fmus, params):
    """Controller and plant FMU in the master's order give the throw of cosim.simulate_throw
    (controller FMU + ArmPlant in cosim.master): every controller output and input of every
    sample and the target error agree to 1e-12 (the same code sees the same numbers; measured:
    identical)."""
    ctl, arm = params
    loop = run_loop(*fmus, ctl, arm, "gauss-seidel")
    ref = cosim.simulate_throw(controller=PRESET)
    assert loop.controller.shape[0] == ref.data.shape[0] > 100
    for i, name in enumerate(loop.controller_names):
        assert np.max(np.abs(loop.controller[:, i] - ref.column(name))) <= 1e-12, name
    sensors = np.column_stack([ref.column(n) for n in INPUTS])
    assert np.max(np.abs(loop.inputs - sensors)) <= 1e-12
    assert loop.hit and ref.flight["status"] == "hit"
    assert abs(loop.target_error - ref.target_error) <= 1e-12
    assert loop.saturated_samples == ref.saturated_samples == 0


def test_jacobi_loop_applies_the_torque_one_sample_late_and_the_controller_shakes(
        fmus, params):
    """Jacobi order: the plant applies at sample k the controller's torque of sample k-1. With
    that delay the controller (output_delay = 0: no compensation) goes unstable: KD2 acts on the
    0.01 kg m^2 rotor behind the belt, KD2 / J = 100 1/s against 6 ms of delay. Measured with
    this sample's measured rates in the feedback (adapt_rate_blend = 0, rate_estimate = 0): 85
    saturated samples before the outcome, e2 up to 2.1 rad, the object lands without a hit; with
    the default rate_estimate its sensing check takes the shaking for noisy encoders and switches
    to the rate filter: 43 saturated samples and a hit at e = -0.35 m; with the default blend 58
    saturated samples, e2 up to 2.2 rad, and a hit near the mark (-0.006 m: the release search
    finds a release that lands, from a throw that is far off its reference). The Gauss-Seidel loop
    has 0 saturated samples. Bounds: at least 50 (blend 0), 20 (blend 0, the sensing check) and 20
    (default) saturated samples, e2 beyond 1 rad, no hit within 0.2 m with blend 0."""
    ctl, arm = params
    loop = run_loop(*fmus, {**ctl, "adapt_rate_blend": 0.0, "rate_estimate": 0}, arm, "jacobi")
    tau = np.column_stack([loop.ctl("tau1"), loop.ctl("tau2")])
    assert np.array_equal(loop.applied[1:, :2], tau[:-1])
    assert not loop.hit
    assert loop.arm("flight_status")[-1] in (3, 4)            # landed or away
    assert loop.saturated_samples >= 50
    assert np.max(np.abs(loop.ctl("e2"))) > 1.0
    checked = run_loop(*fmus, {**ctl, "adapt_rate_blend": 0.0}, arm, "jacobi")
    assert checked.saturated_samples >= 20 and np.max(np.abs(checked.ctl("e2"))) > 1.0
    assert not checked.hit or abs(checked.target_error) > 0.2
    blended = run_loop(*fmus, ctl, arm, "jacobi")
    assert blended.saturated_samples >= 20 and np.max(np.abs(blended.ctl("e2"))) > 1.0


def test_jacobi_loop_with_output_delay_1_hits_within_2_cm_of_the_gauss_seidel_throw(fmus, params):
    """output_delay = 1 in the Jacobi loop: the controller computes sample k+1's law from the state
    it predicts for t_k+1, so its output arrives when it is meant for. Measured: 0 saturated
    samples, release at 0.330 s as in the Gauss-Seidel throw, e = -0.0252 m against -0.0275 m.
    Bounds: no saturation, |e - e_GS| <= 1 cm."""
    ctl, arm = params
    gs = run_loop(*fmus, ctl, arm, "gauss-seidel")
    jac = run_loop(*fmus, {**ctl, "output_delay": 1}, arm, "jacobi")
    assert jac.hit and jac.saturated_samples == 0
    assert jac.ctl("t_release")[-1] == gs.ctl("t_release")[-1]
    assert abs(jac.target_error - gs.target_error) <= 0.01


def test_output_delay_1_in_a_gauss_seidel_loop_applies_each_output_a_sample_early(fmus, params):
    """The parameter must match the master: with output_delay = 1 under Gauss-Seidel the law of
    sample k+1 acts over [t_k, t_k+1), one sample early. Measured: 4 saturated samples, a hit at
    e = -0.156 m (with adapt_rate_blend = 0: 46 saturated, +0.23 m). Bounds: saturation, no hit
    within 0.1 m."""
    ctl, arm = params
    loop = run_loop(*fmus, {**ctl, "output_delay": 1}, arm, "gauss-seidel")
    assert loop.saturated_samples >= 2
    assert not loop.hit or abs(loop.target_error) > 0.1


def _ten_disturbed(fmus, ctl):
    """(Gauss-Seidel, compensated Jacobi) loops of the paper experiment's ten disturbance
    realisations (seed 1), each a fresh throw from the initial estimates."""
    from cosim.scenario import load_scenario
    sc = load_scenario()
    for i in range(10):
        cfg = sc.disturbance.sample(np.random.default_rng([sc.experiment.seed, i])).apply(sc.plant)
        arm = {**dataclasses.asdict(cfg), "theta1_0": 0.0, "theta2_0": 0.0}
        yield (run_loop(*fmus, ctl, arm, "gauss-seidel"),
               run_loop(*fmus, {**ctl, "output_delay": 1}, arm, "jacobi"))


def test_jacobi_with_output_delay_1_over_the_ten_disturbed_throws(fmus, params):
    """The paper experiment's ten disturbance realisations (seed 1: friction, payload, latency,
    2^17-count encoders with noise) in the Gauss-Seidel loop and in the compensated Jacobi loop.
    Measured: no saturated sample in either, every throw releases at the same instant in both,
    |e - e_GS| at most 7.0 mm (mean 4.1 mm). Bounds: no saturation, all hit, each within 1 cm."""
    ctl, _ = params
    for i, (gs, jac) in enumerate(_ten_disturbed(fmus, ctl)):
        assert gs.hit and jac.hit, i
        assert gs.saturated_samples == jac.saturated_samples == 0, i
        assert abs(jac.target_error - gs.target_error) <= 0.01, i


def test_the_papers_own_controller_with_output_delay_1_is_fragile_on_the_disturbed_throws(fmus):
    """Why the SSP's preset is the project's controller: the paper's own law and predictor
    (preset "paper", its forward search, the rule's gains) with output_delay = 1 in the Jacobi
    loop. Measured on the ten throws: neither loop saturates and all hit, but the forward search
    picks other samples in the Jacobi loop: 7 of the 10 land more than 5 cm from the Gauss-Seidel
    throw (up to 0.23 m). Bounds: no saturation, all hit, at least 3 more than 5 cm apart."""
    ctl, _ = scenario_parameters(controller="paper")
    runs = list(_ten_disturbed(fmus, ctl))
    assert all(gs.hit and jac.hit and gs.saturated_samples == jac.saturated_samples == 0 for gs, jac in runs)
    assert sum(abs(jac.target_error - gs.target_error) > 0.05 for gs, jac in runs) >= 3