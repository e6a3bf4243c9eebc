"""The closed loop of the two FMUs (controller + plant FMU) stepped by fmpy (tests/two_fmus.py):
in Gauss-Seidel order it is our master's throw; in Jacobi order (the order of the SSP masters)
the torque reaches the plant one sample late and the paper's controller fails."""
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
    ref = cosim.simulate_throw(controller="proposed")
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
    that delay the paper's controller (mode 2, no compensation) goes unstable: KD2 acts on the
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
