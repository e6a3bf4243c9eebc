"""The rigid model of the arm (Eq. 1, docs/design.md section 5): the paper's nine parameters of a
plant configuration, and the torques of the model. The controller's nominal model and the "true"
parameters the estimates are compared with both come from here."""
from __future__ import annotations

import numpy as np


def _hand_load_kg(c, held: bool = True) -> float:
    return c.hand_mass_kg + (c.object_mass_kg if held else 0.0)


def rigid_parameters(config, held: bool = True) -> dict:
    """The paper's nine rigid-model parameters (Eq. 1, docs/design.md section 5) of this plant.

    Belt infinitely stiff (phi_m2 = theta2), rotor inertias included (J_r1 in M11, J_r2 in M22),
    the object included at the hand when `held` (the default). Units: M11, M12, M22 in kg m^2,
    Mg1, Mg2 in N m, D1, D2 in N m s/rad, F1, F2 in N m.

        M11 = J_r1 + I1 + m1 lc1^2 + (m2 + m_h + m_o) l1^2
        M22 = J_r2 + I2 + m2 lc2^2 + (m_h + m_o) l2^2
        M12 = l1 (m2 lc2 + (m_h + m_o) l2)
        Mg1 = g (m1 lc1 + (m2 + m_h + m_o) l1),   Mg2 = g (m2 lc2 + (m_h + m_o) l2)
    """
    c = config
    mh = _hand_load_kg(c, held)
    l1, l2 = c.link1_length_m, c.link2_length_m
    m1, m2 = c.link1_mass_kg, c.link2_mass_kg
    g = c.gravity_m_per_s2
    return {
        "M11": c.rotor1_inertia_kgm2 + c.link1_inertia_com_kgm2 + m1 * c.link1_com_m**2
        + (m2 + mh) * l1**2,
        "M12": l1 * (m2 * c.link2_com_m + mh * l2),
        "M22": c.rotor2_inertia_kgm2 + c.link2_inertia_com_kgm2 + m2 * c.link2_com_m**2 + mh * l2**2,
        "Mg1": g * (m1 * c.link1_com_m + (m2 + mh) * l1),
        "Mg2": g * (m2 * c.link2_com_m + mh * l2),
        "D1": c.shoulder_viscous_Nms_per_rad,
        "D2": c.elbow_viscous_Nms_per_rad,
        "F1": c.shoulder_coulomb_Nm,
        "F2": c.elbow_coulomb_Nm,
    }


def rigid_model_torque(p: dict, q, qd, qdd) -> np.ndarray:
    """Eq. 1 (docs/design.md section 5): the torques (tau1, tau2) of the rigid model, sgn(0) = 0.

    q, qd, qdd: absolute angles, rates, accelerations with a trailing joint axis of length 2
    (shape (2,) for one state, (..., 2) for many); p: the nine parameters by name as
    rigid_parameters() gives them (scalars, or arrays broadcasting against q[..., 0]). Returns
    shape (..., 2).

        tau1 = M11 a1 + M12 c a2 - M12 s w2^2 + D1 w1 + F1 sgn(w1) + Mg1 cos th1
        tau2 = M12 c a1 + M22 a2 + M12 s w1^2 + D2 (w2 - w1) + F2 sgn(w2 - w1) + Mg2 cos th2
    with s, c = sin, cos(th2 - th1).
    """
    q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
    for name, x in (("q", q), ("qd", qd), ("qdd", qdd)):
        if x.ndim == 0 or x.shape[-1] != 2:
            raise ValueError(f"rigid_model_torque: {name} must have a trailing joint axis of "
                             f"length 2, got shape {x.shape}")
    th1, th2 = q[..., 0], q[..., 1]
    w1, w2 = qd[..., 0], qd[..., 1]
    a1, a2 = qdd[..., 0], qdd[..., 1]
    s, c = np.sin(th2 - th1), np.cos(th2 - th1)
    M11, M12, M22 = p["M11"], p["M12"], p["M22"]
    t1 = (M11 * a1 + M12 * c * a2 - M12 * s * w2**2 + p["D1"] * w1 + p["F1"] * np.sign(w1)
          + p["Mg1"] * np.cos(th1))
    t2 = (M12 * c * a1 + M22 * a2 + M12 * s * w1**2 + p["D2"] * (w2 - w1)
          + p["F2"] * np.sign(w2 - w1) + p["Mg2"] * np.cos(th2))
    return np.stack([t1, t2], axis=-1)
