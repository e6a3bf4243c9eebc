"""Helpers of the plant's tests and benchmark (not product code): a self-contained demo throw (not
the project's controller) and the rigid model's accelerations.

The reference follows design.md section 2 (quadratic-in-time acceleration to the release speed,
constant speed around the release, mirrored deceleration) for the paper's release point
p_r = [0.265, 0.54] m and mark [-2.0, 0.5] m with a chosen flight time; the torque is the rigid
model (Eq. 1) along the reference plus a PD on the motor encoders. Release at the sample nearest
the planned release time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plant import ArmPlant, PlantConfig, rigid_model_torque, rigid_parameters


@dataclass
class DemoThrow:
    p_release: tuple = (0.265, 0.54)
    target: tuple = (-2.0, 0.5)
    """The mark the reference is planned for (independent of the plant's target plane)."""
    flight_time_s: float = 0.476
    t_c_s: float = 0.03
    kp: tuple = (150.0, 40.0)
    kd: tuple = (6.0, 1.0)


def _ik(c: PlantConfig, x, y):
    l1, l2 = c.link1_length_m, c.link2_length_m
    D = (x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    el = -math.acos(D)  # theta1 >= theta2
    th1 = math.atan2(y, x) - math.atan2(l2 * math.sin(el), l1 + l2 * math.cos(el))
    return th1, th1 + el


class Reference:
    """q_d(t), q_d'(t), q_d''(t) per joint (design.md section 2, mirrored deceleration)."""

    def __init__(self, c: PlantConfig, d: DemoThrow, q0=(0.0, 0.0)):
        xr, yr = d.p_release
        th = _ik(c, xr, yr)
        tf = d.flight_time_s
        xe, ye = d.target
        xd = (xe - xr) / tf
        yd = (ye - yr + 0.5 * c.gravity_m_per_s2 * tf * tf) / tf
        l1, l2 = c.link1_length_m, c.link2_length_m
        J = np.array([[-l1 * math.sin(th[0]), -l2 * math.sin(th[1])],
                      [l1 * math.cos(th[0]), l2 * math.cos(th[1])]])
        w = np.linalg.solve(J, [xd, yd])
        r = [(th[j] - q0[j]) / w[j] for j in range(2)]
        tc = d.t_c_s
        self.t_S1 = 2 * (max(r) - tc)
        self.t_r = self.t_S1 + tc
        self.Ta = [2 * (rj - tc) for rj in r]
        self.start = [self.t_S1 - Ta for Ta in self.Ta]
        self.t_S2 = self.t_r + tc
        self.q0, self.w, self.q_r = q0, w, th

    def __call__(self, t):
        q, qd, qdd = np.zeros(2), np.zeros(2), np.zeros(2)
        for j in range(2):
            w, Ta, ts = self.w[j], self.Ta[j], self.start[j]
            qa = self.q0[j] + w * Ta / 2  # angle at t_S1
            if t <= ts:
                q[j] = self.q0[j]
            elif t <= self.t_S1:
                tau = t - ts
                k = 6 * w / Ta**3
                qdd[j] = k * tau * (Ta - tau)
                qd[j] = k * (Ta * tau**2 / 2 - tau**3 / 3)
                q[j] = self.q0[j] + k * (Ta * tau**3 / 6 - tau**4 / 12)
            elif t <= self.t_S2:
                q[j], qd[j] = qa + w * (t - self.t_S1), w
            else:
                q2 = qa + w * (self.t_S2 - self.t_S1)
                tau = min(t - self.t_S2, Ta)
                k = 6 * w / Ta**3
                qdd[j] = -k * tau * (Ta - tau)
                qd[j] = w - k * (Ta * tau**2 / 2 - tau**3 / 3)
                q[j] = q2 + w * tau - k * (Ta * tau**3 / 6 - tau**4 / 12)
        return q, qd, qdd


def demo_torque(p, ref, demo: DemoThrow, t: float, m) -> np.ndarray:
    """The demo controller's torque at t from the sensors m: Eq. 1 on the reference (the plant's
    true rigid parameters p) plus PD on the motor encoders."""
    q, qd, qdd = ref(t)
    tau = rigid_model_torque(p, q, qd, qdd)
    tau[0] += demo.kp[0] * (q[0] - m[0]) + demo.kd[0] * (qd[0] - m[2])
    tau[1] += demo.kp[1] * (q[1] - m[1]) + demo.kd[1] * (qd[1] - m[3])
    return tau


def pd_throw(plant: ArmPlant, t_end: float = 0.8, demo: DemoThrow | None = None,
             release: bool = True, record: bool = False):
    """Reset the plant, run the demo throw to t_end in sample_period_s chunks and return
    (flight_result, trace) where trace is a list of PlantState (empty unless record)."""
    c = plant.config
    d = demo or DemoThrow()
    ref = Reference(c, d)
    p = rigid_parameters(c)
    Ts = c.sample_period_s
    k_r = round(ref.t_r / Ts)
    n = round(t_end / Ts)
    plant.reset()
    trace = []
    for k in range(n):
        tau = demo_torque(p, ref, d, k * Ts, plant.sensors())
        plant.step((tau[0], tau[1]), release=release and k == k_r)
        if record:
            trace.append(plant.state())
    return plant.flight_result(), trace


def rigid_mass(p, th1, th2):
    c = math.cos(th2 - th1)
    return np.array([[p["M11"], p["M12"] * c], [p["M12"] * c, p["M22"]]])


def rigid_accel(p, q, qd, tau, elbow_reaction=True):
    """Accelerations of Eq. 1 solved for q''. With elbow_reaction, the elbow bearing friction
    f = D2 (th2'-th1') + F2 sgn(th2'-th1') also acts, reversed, on link 1 (tau1 side: -f on the
    right, i.e. +f added to the model torque), which Eq. 1 leaves out (plant/README.md)."""
    rest = rigid_model_torque(p, q, qd, (0.0, 0.0))
    if elbow_reaction:
        w = qd[1] - qd[0]
        rest[0] -= p["D2"] * w + p["F2"] * np.sign(w)
    return np.linalg.solve(rigid_mass(p, *q), np.asarray(tau) - rest)
