"""The belt twist the controller cannot see: motor-2 encoder vs the true link-2 angle.

Physics: the rotor of motor 2 obeys J_r2 phi'' = tau2 - k twist - d twist', so with the link
following the rigid model the quasi-static twist is (tau2 - J_r2 th2''_rigid) / k: the torque the
belt transmits to link 2 over its stiffness.
"""

import math

import numpy as np

from plant import ArmPlant, PlantConfig, rigid_parameters
from plant_helpers import DemoThrow, Reference, demo_torque, rigid_accel



def test_encoder2_minus_link2_is_transmitted_torque_over_k_during_acceleration():
    """Demo throw, acceleration stage 0.03-0.15 s (tau2 up to 9 N m): measured
    theta2_m - theta2 against (tau2 - J_r2 th2''_rigid) / k at each sample. The twist reaches
    ~20 mrad (400 encoder counts of a 2^17 encoder), so it is visible; the belt vibration
    excited by the 6 ms torque steps (steps of ~0.5 N m, i.e. ~1e-3 rad over k) rides on it, so
    the agreement is asserted as a mean ratio within 8 % and a worst deviation below 15 % of the
    peak twist. Encoder 1 reads theta1 exactly (link 1 is driven directly)."""
    cfg = PlantConfig()
    p = rigid_parameters(cfg)
    plant = ArmPlant(cfg)
    d = DemoThrow()
    ref = Reference(cfg, d)
    meas, pred = [], []
    for k in range(26):
        tau = demo_torque(p, ref, d, k * cfg.sample_period_s, plant.sensors())
        plant.step(tau)
        st, ms = plant.state(), plant.sensors()
        assert ms[0] == st.theta1 and ms[1] == st.rotor2_angle
        if st.t >= 0.03 - 1e-12:
            a = rigid_accel(p, (st.theta1, st.theta2), (st.omega1, st.omega2), tau)
            meas.append(ms[1] - st.theta2)
            pred.append((tau[1] - cfg.rotor2_inertia_kgm2 * a[1]) / cfg.belt_stiffness_Nm_per_rad)
    meas, pred = np.array(meas), np.array(pred)
    assert meas.max() > 0.015
    assert abs(np.mean(meas / pred) - 1.0) < 0.08
    assert np.max(np.abs(meas - pred)) < 0.15 * pred.max()


def test_static_preload_twist_is_gravity_torque_over_k():
    """At rest at q0 = (0, 0) with preload: twist = Mg2 / k = 1.7446 / 400 = 4.36 mrad, and the
    gravity-holding torque keeps it there (|drift| < 1e-12 rad over 0.12 s)."""
    cfg = PlantConfig()
    p = rigid_parameters(cfg)
    plant = ArmPlant(cfg)
    tw0 = plant.state().belt_twist
    assert math.isclose(tw0, p["Mg2"] / cfg.belt_stiffness_Nm_per_rad, rel_tol=1e-12)
    for _ in range(20):
        plant.step((p["Mg1"], p["Mg2"]))
    st = plant.state()
    assert abs(st.belt_twist - tw0) < 1e-12 and abs(st.theta1) < 1e-12
