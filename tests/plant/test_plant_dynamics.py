"""The Exudyn arm against the paper's rigid model (Eq. 1) with the parameters of rigid_parameters().

Physics: with the belt twist at its quasi-static value, the Exudyn model's instantaneous
accelerations must equal those of the rigid model; with a very stiff belt, the simulated motion
must follow the rigid model to within the belt's compliance.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant import ArmPlant, PlantConfig, rigid_parameters
from plant.rigid import rigid_model_torque
from plant_helpers import rigid_accel


@pytest.mark.parametrize("elbow_friction", [True, False])
def test_accelerations_equal_eq1_at_random_states_with_quasi_static_belt(elbow_friction):
    """At 30 random states (angles, rates with |v| > v_reg so sgn is not regularised, torques)
    the belt is given the twist that carries link 2's rigid-model torque, k*twist = tau2 -
    J_r2 th2''; then Exudyn's theta1'', theta2'' and the rotor's phi'' must all equal Eq. 1's
    accelerations. Both sides are exact, so the tolerance is floating point: 1e-9 rad/s^2 on
    accelerations of order 10-100 rad/s^2. Without elbow friction plain Eq. 1 holds exactly;
    with it, Eq. 1 plus the elbow friction's reaction on link 1."""
    cfg = PlantConfig()
    if not elbow_friction:
        cfg.elbow_viscous_Nms_per_rad = 0.0
        cfg.elbow_coulomb_Nm = 0.0
    p = rigid_parameters(cfg)
    plant = ArmPlant(cfg)
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(30):
        q = rng.uniform(-math.pi, math.pi, 2)
        qd = rng.uniform(0.5, 10.0, 2) * rng.choice([-1, 1], 2)
        while abs(qd[1] - qd[0]) < 0.5:
            qd[1] += 1.0
        tau = rng.uniform(-10.0, 10.0, 2)
        a = rigid_accel(p, q, qd, tau)
        twist = (tau[1] - cfg.rotor2_inertia_kgm2 * a[1]) / cfg.belt_stiffness_Nm_per_rad
        ex = plant.accelerations_at((q[0], q[1], q[1] + twist), (qd[0], qd[1], qd[1]), tau)
        worst = max(worst, np.max(np.abs(ex - [a[0], a[1], a[1]])))
    assert worst < 1e-9


def test_rigid_parameters_of_the_defaults():
    """The nine parameters from the masses, COMs, inertias (hand-computed, README table):
    M11 = J_r1 + I1 + m1 lc1^2 + (m2 + m_h + m_o) l1^2 etc."""
    p = rigid_parameters(PlantConfig())
    l = 0.304
    exp = {
        "M11": 0.01 + l**2 / 12 + 0.152**2 + (0.85 + 0.15 + 0.01) * l**2,
        "M12": l * (0.85 * 0.152 + 0.16 * l),
        "M22": 0.01 + 0.85 * l**2 / 12 + 0.85 * 0.152**2 + 0.16 * l**2,
        "Mg1": 9.81 * (0.152 + 1.01 * l),
        "Mg2": 9.81 * (0.85 * 0.152 + 0.16 * l),
        "D1": 0.05, "D2": 0.05, "F1": 0.1, "F2": 0.1,
    }
    for k, v in exp.items():
        assert p[k] == pytest.approx(v, rel=1e-12), k
    q = rigid_parameters(PlantConfig(), held=False)
    assert p["Mg2"] - q["Mg2"] == pytest.approx(9.81 * 0.01 * l, rel=1e-12)


def test_stiff_belt_motion_follows_rigid_model():
    """A 0.3 s motion under smooth torques with a 100x stiffer belt (k = 4e4 N m/rad, mode
    ~390 Hz, internal step 0.1 ms, belt damping 5 % ) against Eq. 1 integrated by scipy (rtol
    1e-10). The belt's compliance leaves a difference of the order of the twist,
    tau2 / k ~ 3 / 4e4 = 7.5e-5 rad; the angles must agree to 1e-4 rad (measured: 1.2e-5), and
    the default belt (k = 400) must differ at least 30x more (the compliance effect scales with
    1/k, 100x here; measured 1.2e-3 rad)."""
    def run(k, d, h):
        # friction off: sgn() near rest would make the reference integrator chatter; friction
        # is checked by the acceleration test above
        cfg = PlantConfig(belt_stiffness_Nm_per_rad=k, belt_damping_Nms_per_rad=d,
                          internal_step_s=h, shoulder_viscous_Nms_per_rad=0.0,
                          shoulder_coulomb_Nm=0.0, elbow_viscous_Nms_per_rad=0.0,
                          elbow_coulomb_Nm=0.0)
        p = rigid_parameters(cfg)
        plant = ArmPlant(cfg)
        plant.reset(preload_belt=True)

        def tau(t):
            s = 0.5 * (1 - math.cos(math.pi * min(t / 0.1, 1.0)))  # smooth ramp over 0.1 s
            return (p["Mg1"] + 3.0 * s, p["Mg2"] + 1.5 * s)

        Ts = cfg.sample_period_s
        n = 50
        # the plant holds the torque over each chunk: integrate Eq. 1 with the same holds
        y = np.zeros(4)
        errs = []
        for kk in range(n):
            t = kk * Ts
            tk = tau(t)
            plant.step(tk)
            sol = solve_ivp(lambda _t, s: np.r_[s[2:], rigid_accel(p, s[:2], s[2:], tk)],
                            (t, t + Ts), y, rtol=1e-10, atol=1e-12)
            y = sol.y[:, -1]
            st = plant.state()
            errs.append(max(abs(st.theta1 - y[0]), abs(st.theta2 - y[1])))
        return max(errs), abs(st.belt_twist)

    err_stiff, _ = run(4.0e4, 2.0, 1.0e-4)
    err_default, _ = run(400.0, 0.1, 5.0e-4)
    print(f"max angle difference to Eq. 1: stiff belt {err_stiff:.3g} rad, default {err_default:.3g} rad")
    assert err_stiff < 1e-4
    assert err_default / err_stiff > 30.0  # compliance effect scales with 1/k (100x here)


@pytest.mark.parametrize("w", [0.005, 0.0125, 0.025, 0.05, 0.5])
def test_coulomb_friction_is_linear_inside_the_regularisation_zone(w):
    """The documented law: F v / v_reg for |v| <= v_reg, F sgn(v) beyond (v_reg = the band the
    plant chose, plant.numerics: 0.025 rad/s, the floor, with the friction of the other joints off).
    The generalised force the shoulder Coulomb friction adds, M (a_with - a_without), must be
    -0.1 min(|w| / v_reg, 1) sgn(w) N m on theta1 and nothing elsewhere (1e-12 N m)."""
    import dataclasses
    from plant.config import flexible_mass_matrix
    base = PlantConfig(shoulder_coulomb_Nm=0.0, shoulder_viscous_Nms_per_rad=0.0,
                       elbow_coulomb_Nm=0.0, elbow_viscous_Nms_per_rad=0.0)
    fr = dataclasses.replace(base, shoulder_coulomb_Nm=0.1)
    state = ((0.3, 0.1, 0.1), (w, 0.0, 0.0), (0.0, 0.0))
    plant = ArmPlant(fr)
    da = plant.accelerations_at(*state) - ArmPlant(base).accelerations_at(*state)
    f = flexible_mass_matrix(base, 0.1 - 0.3) @ da
    v_reg = plant.numerics.friction_regularisation_rad_per_s
    expected = -0.1 * min(abs(w) / v_reg, 1.0) * np.sign(w)
    assert np.allclose(f, [expected, 0.0, 0.0], atol=1e-12, rtol=0)


def test_rigid_model_torque_is_vectorised_over_leading_axes():
    """Arrays of states (shape (4, 5, 2)) give the same torques as one state at a time, bit for
    bit, with parameters as rigid_parameters() gives them or as arrays broadcasting against the
    states; a missing joint axis is refused."""
    rng = np.random.default_rng(4)
    p = rigid_parameters(PlantConfig())
    q, qd, qdd = (rng.uniform(-3, 3, (4, 5, 2)) for _ in range(3))
    qd[0, 0] = 0.0  # sgn(0) = 0
    tau = rigid_model_torque(p, q, qd, qdd)
    assert tau.shape == (4, 5, 2)
    for i in range(4):
        for j in range(5):
            assert np.array_equal(tau[i, j], rigid_model_torque(p, q[i, j], qd[i, j], qdd[i, j]))
    scaled = {k: v * np.linspace(0.5, 1.5, 5) for k, v in p.items()}
    tau_s = rigid_model_torque(scaled, q, qd, qdd)
    assert np.allclose(tau_s[:, 2], tau[:, 2], rtol=1e-15, atol=0)  # factor 1 at index 2
    with pytest.raises(ValueError, match="trailing joint axis of length 2"):
        rigid_model_torque(p, q[..., 0], qd[..., 0], qdd[..., 0])


def test_the_planner_uses_the_plants_rigid_model():
    """cosim.trajectory.rigid_torque is plant.rigid_model_torque with the FMU's parameter order."""
    from cosim import trajectory
    rng = np.random.default_rng(5)
    q, qd, qdd = (rng.uniform(-3, 3, (50, 2)) for _ in range(3))
    p = dict(zip(trajectory.PHI_NAMES, trajectory.NOMINAL_PHI))
    assert np.array_equal(trajectory.rigid_torque(q, qd, qdd), rigid_model_torque(p, q, qd, qdd))
