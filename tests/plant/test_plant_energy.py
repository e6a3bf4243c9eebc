"""Energy conservation of the Exudyn arm without friction and damping (zero torque).

Physics: with no friction, no belt damping and no motor torque the arm (links, rotors, hand,
held object, belt spring, gravity) is conservative: T + V is constant. At release the object
leaves with the hand's velocity, so arm energy (without the object) + object energy is constant.
"""

import math

import pytest

from plant import ArmPlant, PlantConfig, rigid_parameters


def lossless(step=0.0):
    return PlantConfig(internal_step_s=step, shoulder_viscous_Nms_per_rad=0.0, shoulder_coulomb_Nm=0.0,
                       elbow_viscous_Nms_per_rad=0.0, elbow_coulomb_Nm=0.0,
                       belt_damping_Nms_per_rad=0.0)


def arm_energy(cfg, st, held=True):
    """T = 1/2 w^T M w in absolute coordinates (theta1, theta2, phi_m2) from the rigid map,
    V = Mg1 sin th1 + Mg2 sin th2 (gravity) + k twist^2 / 2 (belt)."""
    p = rigid_parameters(cfg, held)
    c = math.cos(st.theta2 - st.theta1)
    Jr = cfg.rotor2_inertia_kgm2
    T = 0.5 * (p["M11"] * st.omega1**2 + 2 * p["M12"] * c * st.omega1 * st.omega2
               + (p["M22"] - Jr) * st.omega2**2 + Jr * st.rotor2_rate**2)
    V = (p["Mg1"] * math.sin(st.theta1) + p["Mg2"] * math.sin(st.theta2)
         + 0.5 * cfg.belt_stiffness_Nm_per_rad * st.belt_twist**2)
    return T + V


# Tolerance: the arm falls from (0.3, -0.5) rad and swings with kinetic energies up to ~5 J; RK4
# at 0.5 ms has a relative energy error per step of order (omega h)^6 / 144 for the fastest
# (belt) mode, omega h = 2 pi 39 Hz * 0.5 ms = 0.12, i.e. 2e-8 per step and ~3e-5 of the belt's
# ~0.05 J over 1600 steps; so 2e-6 J (measured: 1.5e-7 J) is the integrator's own error bound.
# At the automatic step (1.2 ms, omega h = 0.30) the same estimate gives 4.5e-6 per step, ~3e-3
# of the belt's energy over 670 steps, i.e. 1.5e-4 J; 4e-5 J is asserted (measured: 1.2e-5 J),
# 1e-5 of the kinetic energy and 250 times below what a wrong mass switch at release shows.
STEPS_TOL_J = [(0.0005, 2e-6), (0.0, 4e-5)]


@pytest.mark.parametrize("step,tol", STEPS_TOL_J)
def test_energy_conserved_over_a_0p8_s_swing_with_zero_torque(step, tol):
    cfg = lossless(step)
    plant = ArmPlant(cfg)
    plant.reset(q0=(0.3, -0.5))
    E0 = arm_energy(cfg, plant.state())
    dev = 0.0
    for _ in range(134):
        plant.step((0.0, 0.0))
        st = plant.state()
        dev = max(dev, abs(arm_energy(cfg, st) - E0))
    assert st.t == pytest.approx(0.804)
    assert abs(st.theta1 - 0.3) > 1.0  # it really swung
    assert dev < tol


@pytest.mark.parametrize("step,tol", STEPS_TOL_J)
def test_energy_conserved_through_the_release(step, tol):
    """Release at 0.3 s; afterwards arm energy with link 2 without the object plus the object's
    kinetic and potential energy m (v^2/2 + g y) must equal the initial energy. A wrong mass
    switch (object left in link 2, or removed with an impulse) would show as ~m v^2/2 ~ 1e-2 J."""
    cfg = lossless(step)
    plant = ArmPlant(cfg)
    plant.reset(q0=(0.3, -0.5))
    E0 = arm_energy(cfg, plant.state())
    m, g = cfg.object_mass_kg, cfg.gravity_m_per_s2
    dev = 0.0
    for k in range(134):
        plant.step((0.0, 0.0), release=(k == 50))
        st = plant.state()
        if plant.flight_result().status not in ("held", "pending", "away"):
            break  # object stopped at the floor: its energy is no longer tracked
        if st.released:
            E = (arm_energy(cfg, st, held=False)
                 + m * (0.5 * (st.object_xdot**2 + st.object_ydot**2) + g * st.object_y))
        else:
            E = arm_energy(cfg, st)
        dev = max(dev, abs(E - E0))
    assert plant.state().released
    assert dev < tol
