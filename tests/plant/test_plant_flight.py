"""The object's flight: held at the hand, released (with latency), flying under gravity in
Exudyn until the plane x = x_e, and every way a throw can fail to get there."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant import ArmPlant, PlantConfig
from plant_helpers import pd_throw


def test_free_flight_hits_the_plane_on_the_analytic_parabola():
    """Drag off: from the release state (x0, y0, vx, vy) the parabola gives
    t* = (x_e - x0)/vx, y = y0 + vy t* - g t*^2/2 at the plane. Exudyn's RK4 integrates a
    parabola exactly (polynomial of degree 2) and the Hermite crossing is exact for it, so 1e-6 m
    leaves room only for round-off."""
    cfg = PlantConfig()
    r, _ = pd_throw(ArmPlant(cfg))
    assert r.status == "hit"
    x0, y0, vx, vy = r.release_state
    ts = (cfg.target_x_m - x0) / vx
    y = y0 + vy * ts - 0.5 * cfg.gravity_m_per_s2 * ts**2
    assert r.y_hit == pytest.approx(y, abs=1e-6)
    assert r.t_hit - r.release_time == pytest.approx(ts, abs=1e-9)
    assert r.target_error == pytest.approx(cfg.target_y_m - r.y_hit, abs=0)
    # the demo throw is aimed at the mark: a sanity check of the whole chain, within 5 cm
    assert abs(r.target_error) < 0.05


def test_air_drag_shortens_the_throw_as_first_order_theory_predicts():
    """Drag on (C_d 0.47, 30 mm, 10 g, rho 1.2): k = rho C_d A / (2 m) = 0.0199 1/m, at 5.4 m/s a
    deceleration k v^2 ~ 0.58 m/s^2 = 6 % of g. To first order the drag displaces the object
    by d(t) = -int_0^t (t - s) k |v(s)| v(s) ds along the drag-free path, and the hit height
    changes by d_y - (v_y/v_x) d_x at the plane. Exudyn must match (i) scipy's integration of
    the drag ODE from the same release state to 1e-5 m and (ii) the first-order estimate to
    10 % (the neglected second-order terms are of relative size k * path ~ 0.02 * 2.4 = 5 %)."""
    cfg0 = PlantConfig()
    cfg = PlantConfig(air_drag=True)
    r0, _ = pd_throw(ArmPlant(cfg0))
    r, _ = pd_throw(ArmPlant(cfg))
    assert r.status == "hit" and r.release_state == r0.release_state
    x0, y0, vx, vy = r.release_state
    g = cfg.gravity_m_per_s2
    k = 0.5 * cfg.air_density_kg_per_m3 * cfg.drag_coefficient * math.pi * 0.015**2 / 0.01

    def rhs(t, s):
        sp = math.hypot(s[2], s[3])
        return [s[2], s[3], -k * sp * s[2], -g - k * sp * s[3]]

    def plane(t, s):
        return s[0] - cfg.target_x_m
    plane.terminal = True
    sol = solve_ivp(rhs, (0, 2), [x0, y0, vx, vy], events=plane, rtol=1e-12, atol=1e-12)
    y_ref = sol.y_events[0][0][1]
    assert r.y_hit == pytest.approx(y_ref, abs=1e-5)

    ts = (cfg.target_x_m - x0) / vx
    s = np.linspace(0.0, ts, 4001)
    v = np.stack([np.full_like(s, vx), vy - g * s])
    a = -k * np.hypot(*v) * v
    d = np.trapezoid((ts - s) * a, s, axis=1)
    dy_first = d[1] - (vy - g * ts) / vx * d[0]
    dy = r.y_hit - r0.y_hit
    assert dy < 0  # falls short
    assert dy == pytest.approx(dy_first, rel=0.10)


def test_release_latency_uses_the_hand_state_between_grid_points():
    """Latency 0.2 ms (not a multiple of the 0.5 ms step): the release state is the Hermite
    interpolant of the hand between grid points. Reference: the same throw with a 0.1 ms step,
    where 0.2 ms is on the grid. The two differ by the interpolation error (hand acceleration
    ~ 100 m/s^2, jerk ~ 1e4 m/s^3: h^3 jerk / 4! ~ 5e-8 m) and RK4's (smaller): 1e-6 m and
    1e-4 m/s in the velocity; the release time is exactly t_k + 0.2 ms."""
    ra, _ = pd_throw(ArmPlant(PlantConfig(release_latency_s=0.0002)))
    rb, _ = pd_throw(ArmPlant(PlantConfig(release_latency_s=0.0002, internal_step_s=0.0001)))
    r0, _ = pd_throw(ArmPlant(PlantConfig()))
    assert ra.release_time == pytest.approx(r0.release_time + 0.0002, abs=1e-12)
    assert np.allclose(ra.release_state[:2], rb.release_state[:2], atol=1e-6, rtol=0)
    assert np.allclose(ra.release_state[2:], rb.release_state[2:], atol=1e-4, rtol=0)
    assert ra.y_hit == pytest.approx(rb.y_hit, abs=1e-5)
    # and the 0.2 ms latency matters: the hand moves ~5.4 m/s * 0.2 ms = 1 mm
    assert math.dist(ra.release_state[:2], r0.release_state[:2]) > 5e-4


def test_halving_the_internal_step_changes_the_hit_height_by_under_a_micrometre():
    """The demo throw at 0.5 ms and 0.25 ms differs by 1.6e-7 m (measured; 1 ms -> 0.5 ms:
    3.5e-7 m). The convergence is only about first order, not RK4's fourth, because the
    regularised Coulomb friction has kinks at |v| = v_reg that the fixed step crosses (the arm
    starts from rest inside that zone); what matters is the size. The bound 1e-6 m is four
    orders of magnitude below the centimetre target errors of Table 1, so the 0.5 ms internal
    step does not contribute to any reported error."""
    ra, _ = pd_throw(ArmPlant(PlantConfig(internal_step_s=0.0005)))
    rb, _ = pd_throw(ArmPlant(PlantConfig(internal_step_s=0.00025)))
    assert ra.status == rb.status == "hit"
    assert abs(ra.y_hit - rb.y_hit) < 1e-6


def test_object_is_held_until_release_and_loads_the_hand():
    """While held the object is at the hand, and its mass loads the hand: the static gravity
    torque at q = 0 is larger by m_o g l2 on joint 2 (rigid map), so a holding torque computed
    without it lets the arm sag (with it the arm stays, test_plant_belt.py)."""
    from plant import rigid_parameters
    cfg = PlantConfig()
    plant = ArmPlant(cfg)
    st = plant.state()
    assert (st.object_x, st.object_y) == (st.hand_x, st.hand_y) and not st.released
    assert plant.flight_result().status == "held"
    # holding torque without the object's m_o g l2 = 0.0298 N m: link 2 (and link 1 through the
    # coupling) sags; over 0.12 s at ~0.6 rad/s^2 that is a few mrad (> 1 mrad asserted)
    p = rigid_parameters(cfg, held=False)
    for _ in range(20):
        plant.step((p["Mg1"], p["Mg2"]))
    st = plant.state()
    assert st.theta2 < -1e-3 and (st.object_x, st.object_y) == (st.hand_x, st.hand_y)


def test_release_at_rest_falls_to_the_floor_as_away():
    """Released from rest at q = 0 (hand at x = 0.608, y = 0): no velocity towards the plane,
    so 'away'; it falls to the floor y = -1 m in sqrt(2 * 1 / g) = 0.4515 s, at x = 0.608."""
    cfg = PlantConfig()
    plant = ArmPlant(cfg)
    from plant import rigid_parameters
    p = rigid_parameters(cfg)
    plant.step((p["Mg1"], p["Mg2"]), release=True)
    assert plant.flight_result().status == "pending"  # in the air; the outcome comes on landing
    r = plant.finish_flight()
    assert r.status == "away" and r.target_error is None and r.y_hit is None
    assert r.end_y == pytest.approx(cfg.floor_y_m, abs=1e-9)
    assert r.end_x == pytest.approx(0.608, abs=1e-9)
    assert r.end_t - r.release_time == pytest.approx(math.sqrt(2.0 / 9.81), abs=1e-9)


def test_a_throw_that_falls_short_is_landed_not_an_error():
    """The demo throw at a plane 20 m away cannot get there: it lands on the floor (y = -1 m)
    somewhere between the release point and the plane and is reported as 'landed'."""
    cfg = PlantConfig(target_x_m=-20.0)
    plant = ArmPlant(cfg)
    pd_throw(plant)
    r = plant.finish_flight()
    assert r.status == "landed" and r.target_error is None
    assert r.end_y == pytest.approx(-1.0, abs=1e-9)
    assert -20.0 < r.end_x < 0.0


def test_a_flight_longer_than_the_limit_is_timeout():
    cfg = PlantConfig(target_x_m=-20.0, floor_y_m=-1000.0, flight_time_max_s=0.5)
    plant = ArmPlant(cfg)
    pd_throw(plant)
    r = plant.finish_flight()
    assert r.status == "timeout" and r.target_error is None
    assert r.end_t - r.release_time == pytest.approx(0.5, abs=0.01)
