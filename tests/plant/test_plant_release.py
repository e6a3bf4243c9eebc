"""Release between samples: step(..., release=True, release_delay=d) commands the release at the
sample time + d (a one-shot timer), the object leaves release_latency_s later, and the hand state
there is the cubic Hermite interpolant between internal grid points."""

import math

import numpy as np
import pytest

from plant import ArmPlant, PlantConfig, rigid_parameters
from plant_helpers import DemoThrow, Reference, demo_torque, pd_throw


def throw_with_delay(cfg, delay, record=False):
    """The demo throw (Eq. 1 feed-forward + PD) with the release commanded `delay` after the
    release sample; returns (flight result, sample time of the release call, trace)."""
    plant = ArmPlant(cfg)
    d = DemoThrow()
    ref, p = Reference(cfg, d), rigid_parameters(cfg)
    Ts = cfg.sample_period_s
    k_r = round(ref.t_r / Ts)
    trace = []
    for k in range(134):
        tau = demo_torque(p, ref, d, k * Ts, plant.sensors())
        plant.step((tau[0], tau[1]), release=k == k_r, release_delay=delay if k == k_r else 0.0)
        if record:
            trace.append(plant.state())
    return plant.finish_flight(), k_r * Ts, trace


@pytest.mark.parametrize("latency", [0.0, 0.0023])
@pytest.mark.parametrize("delay", [0.0, 0.0007, 0.0024, 0.0059999])
def test_object_leaves_at_sample_time_plus_delay_plus_latency(delay, latency):
    """Exact to rounding: t_release = t_k + delay + latency (1e-12 s); the command time is
    t_k + delay, reported by FlightResult and PlantState."""
    r, t_k, trace = throw_with_delay(PlantConfig(release_latency_s=latency), delay, record=True)
    assert r.status == "hit"
    assert r.release_command_time == pytest.approx(t_k + delay, abs=1e-12)
    assert r.release_time == pytest.approx(t_k + delay + latency, abs=1e-12)
    assert trace[-1].release_command_time == r.release_command_time
    assert trace[0].release_command_time is None


def test_a_delay_of_zero_is_the_release_at_the_sample():
    """release_delay = 0 (the default) is the former behaviour; every field of every state and
    the flight result are the same bit for bit (measured also against the plant before the
    delay existed: identical)."""
    cfg = PlantConfig(release_latency_s=0.0023, encoder_counts_per_rev=2**17,
                      encoder_noise_rad=1e-5)
    r0, _, tr0 = throw_with_delay(cfg, 0.0, record=True)
    plant = ArmPlant(cfg)
    r1, tr1 = pd_throw(plant, record=True)
    assert tr1 == tr0[:len(tr1)] and plant.finish_flight() == r0


def test_a_delay_on_the_internal_grid_equals_commanding_at_that_grid_point():
    """d = 2 internal steps: the same as stepping 2 steps and then commanding the release with
    no delay (states within 1e-12 of each other: the chunks are split differently)."""
    cfg = PlantConfig()
    p = rigid_parameters(cfg)
    hi = ArmPlant(cfg).numerics.internal_step_s
    a, b = ArmPlant(cfg), ArmPlant(cfg)
    tau = (p["Mg1"] + 3.0, p["Mg2"] + 1.0)
    for _ in range(10):
        a.step(tau)
        b.step(tau)
    a.step(tau, release=True, release_delay=2 * hi)
    b.step(tau, h=2 * hi)
    b.step(tau, release=True, h=cfg.sample_period_s - 2 * hi)
    sa, sb = a.state(), b.state()
    assert sa.release_time == pytest.approx(sb.release_time, abs=1e-15)
    for f in ("theta1", "theta2", "object_x", "object_y", "object_xdot", "object_ydot"):
        assert getattr(sa, f) == pytest.approx(getattr(sb, f), abs=1e-12), f


def test_a_delay_between_grid_points_gives_the_interpolated_hand_state():
    """Delay 0.7 ms (not on the 1.2 ms grid): the release state is the Hermite interpolant of
    the hand between grid points. Reference: a 0.1 ms step (delay on its grid) with the same
    friction band. Interpolation error ~ h^3 jerk / 4! = 1.7e-9 * 1e4 / 24 = 7e-7 m in position
    plus the integration difference; asserted 1e-6 m and 2e-5 m/s, the hit within 5e-6 m
    (measured 1.7e-7 m, 2.5e-6 m/s, 8.1e-7 m)."""
    auto = PlantConfig()
    band = ArmPlant(auto).numerics.friction_regularisation_rad_per_s
    fine = PlantConfig(internal_step_s=0.0001, friction_regularisation_rad_per_s=band)
    ra, _, _ = throw_with_delay(auto, 0.0007)
    rb, _, _ = throw_with_delay(fine, 0.0007)
    assert np.allclose(ra.release_state[:2], rb.release_state[:2], atol=1e-6, rtol=0)
    assert np.allclose(ra.release_state[2:], rb.release_state[2:], atol=2e-5, rtol=0)
    assert ra.y_hit == pytest.approx(rb.y_hit, abs=5e-6)
    r0, _, _ = throw_with_delay(auto, 0.0)
    assert math.dist(ra.release_state[:2], r0.release_state[:2]) > 3e-3  # 5.4 m/s * 0.7 ms


@pytest.mark.parametrize("bad", [-1e-4, 0.006, 0.01, float("nan"), "0.001", True])
def test_a_delay_outside_the_chunk_is_refused_naming_it(bad):
    plant = ArmPlant()
    with pytest.raises(ValueError, match=r"release_delay = .* allowed: \[0, h = 0.006\) s"):
        plant.step((0.0, 0.0), release=True, release_delay=bad)
    assert plant.t == 0.0 and plant.flight_result().release_command_time is None


def test_a_later_release_command_is_ignored_with_its_delay():
    plant = ArmPlant()
    p = rigid_parameters(plant.config)
    plant.step((p["Mg1"], p["Mg2"]), release=True, release_delay=0.001)
    plant.step((p["Mg1"], p["Mg2"]), release=True, release_delay=0.004)
    assert plant.flight_result().release_command_time == pytest.approx(0.001, abs=1e-15)
