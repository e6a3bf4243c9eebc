"""Stepping contract: determinism, reset, chunking, the encoders."""

import math

import numpy as np
import pytest

from plant import ArmPlant, PlantConfig
from plant.demo import pd_throw


def test_same_inputs_give_bit_identical_traces_and_reset_is_a_fresh_start():
    plant = ArmPlant(PlantConfig(encoder_counts_per_rev=2**17, encoder_noise_rad=1e-5,
                                 release_latency_s=0.0023))
    r1, tr1 = pd_throw(plant, record=True)
    s1 = [plant.sensors()]
    r2, tr2 = pd_throw(plant, record=True)  # pd_throw resets the same instance
    s2 = [plant.sensors()]
    r3, tr3 = pd_throw(ArmPlant(plant.config), record=True)  # a new instance
    assert tr1 == tr2 == tr3 and r1 == r2 == r3 and s1 == s2
    assert r1.status == "hit"


def test_one_chunk_equals_many_small_chunks():
    """Stepping 6 ms at once or as 12 x 0.5 ms with the same torque is the same integration
    (time is n * h_int; only round-off in the step size may differ): 1e-13 rad."""
    a, b = ArmPlant(), ArmPlant()
    for k in range(20):
        tau = (5.0 + 0.1 * k, 2.0)
        a.step(tau)
        for _ in range(12):
            b.step(tau, h=0.0005)
    sa, sb = a.state(), b.state()
    assert sa.t == pytest.approx(sb.t, abs=1e-15)
    assert abs(sa.theta1 - sb.theta1) < 1e-13 and abs(sa.theta2 - sb.theta2) < 1e-13


def test_encoder_quantisation_and_drive_rate():
    """With 4096 counts/rev the angle reads floor(theta / q) q (q = 2 pi / 4096 = 1.53 mrad), so
    0 <= theta - theta_m < q, and the rate is the difference of the last two readings over the
    0.5 ms internal step: a multiple of q / h_int = 3.07 rad/s within q/h of the true rate when
    the rate is smooth."""
    cfg = PlantConfig(encoder_counts_per_rev=4096)
    plant = ArmPlant(cfg)
    q = 2 * math.pi / 4096
    for k in range(40):
        plant.step((6.0, 2.5))
        st, m = plant.state(), plant.sensors()
        assert 0.0 <= st.theta1 - m[0] < q and 0.0 <= st.rotor2_angle - m[1] < q
        assert abs(m[0] / q - round(m[0] / q)) < 1e-6
        assert abs(m[2] * cfg.internal_step_s / q - round(m[2] * cfg.internal_step_s / q)) < 1e-6
        assert abs(m[2] - st.omega1) < q / cfg.internal_step_s + 0.5


def test_encoder_noise_has_the_configured_size_and_is_seeded():
    """At rest (holding torque) the readings scatter with sd = 1e-5 rad about the true angle
    (sample sd within 20 % over 200 readings: the sd of a sample sd of n = 200 is 5 %)."""
    from plant import rigid_parameters
    cfg = PlantConfig(encoder_noise_rad=1e-5, encoder_noise_seed=7)
    p = rigid_parameters(cfg)
    plant = ArmPlant(cfg)
    e = []
    for _ in range(200):
        plant.step((p["Mg1"], p["Mg2"]))
        e.append(plant.sensors()[0] - plant.state().theta1)
    assert np.std(e) == pytest.approx(1e-5, rel=0.2)
    assert abs(np.mean(e)) < 3e-6


def test_drive_rate_is_the_same_for_one_chunk_and_for_internal_steps():
    """The drive differences its last two readings 0.5 ms apart, whatever the master's chunk:
    stepping 6 ms at once or in 0.5 ms chunks gives the same sensor values (1e-9 rad/s)."""
    cfg = PlantConfig(encoder_counts_per_rev=2**17)
    a, b = ArmPlant(cfg), ArmPlant(cfg)
    for k in range(10):
        a.step((6.0, 2.5))
        for _ in range(12):
            b.step((6.0, 2.5), h=cfg.internal_step_s)
        assert np.allclose(a.sensors(), b.sensors(), atol=1e-9, rtol=0)
