"""Benchmark (run on purpose, not collected by pytest): one co-simulated throw against Exudyn's
integration alone of the same internal steps (one SolveSteps call), against the plant alone
stepped with the torques of that throw replayed, and against the same arm in MuJoCo at the same
RK4 step stepped in the same 6 ms chunks from Python with a PD law (skipped with a message if
mujoco is not installed: `pip install mujoco`; not a dependency of the package).

Medians of interleaved runs (a slow spell of the shared machine hits every case alike), of this
thread's CPU time (other processes on the machine disturb it less than the wall time; both are
printed), ratios within the run.

    python benchmarks/bench_cosim.py [--runs 25]
    PLANT_EXUDYN_FAST=1 python benchmarks/bench_cosim.py     # Exudyn's fast module (no range checks)
"""
from __future__ import annotations

import argparse
import math
import statistics
import time

from cosim import master
from cosim.controller_fmu import ControllerFMU
from cosim.fmus import controller_fmu
from cosim.presets import PRESETS
from cosim.scenario import load_scenario
from cosim.tasks import make_plant


MJ = "MuJoCo arm, same step, PD in Python per 6 ms"
MJ_VISCOUS = "the same without Coulomb friction (frictionloss)"


def mujoco_arm(plant, step_s: float, coulomb: bool = True):
    """The paper robot's arm in MuJoCo (MJCF written here from the plant's PlantConfig): link 1 on the
    shoulder hinge, link 2 (bar + hand + the held object) on the elbow hinge, rotor 2 on its own
    hinge on the shoulder axis behind the belt, a fixed tendon (rotor - elbow) with the belt's
    stiffness and damping; the bearings' viscous friction as joint damping and their Coulomb
    friction as frictionloss (if coulomb; MuJoCo's constraint solver then runs at every step);
    the coordinates of the Exudyn tree (link 1 absolute, link 2 and the rotor relative to
    link 1), gravity along -y, RK4 at step_s. The held object is part of link 2 (no free body).
    Returns (model, data, numpy)."""
    import mujoco
    import numpy as np
    c = plant.config
    m2, com2, J2 = plant._link2_inertia(held=True)
    J1 = c.link1_inertia_com_kgm2 + c.rotor1_inertia_kgm2
    Jr = c.rotor2_inertia_kgm2
    twist0 = 0.0   # the spring's rest length: no twist
    xml = f"""
<mujoco model="throwing_arm">
  <option timestep="{step_s!r}" integrator="RK4" gravity="0 {-c.gravity_m_per_s2!r} 0"/>
  <worldbody>
    <body name="link1">
      <joint name="shoulder" type="hinge" axis="0 0 1" damping="{c.shoulder_viscous_Nms_per_rad!r}"
             frictionloss="{c.shoulder_coulomb_Nm if coulomb else 0.0!r}"/>
      <inertial pos="{c.link1_com_m!r} 0 0" mass="{c.link1_mass_kg!r}" diaginertia="{J1!r} {J1!r} {J1!r}"/>
      <body name="link2" pos="{c.link1_length_m!r} 0 0">
        <joint name="elbow" type="hinge" axis="0 0 1" damping="{c.elbow_viscous_Nms_per_rad!r}"
               frictionloss="{c.elbow_coulomb_Nm if coulomb else 0.0!r}"/>
        <inertial pos="{com2!r} 0 0" mass="{m2!r}" diaginertia="{J2!r} {J2!r} {J2!r}"/>
      </body>
      <body name="rotor2">
        <joint name="rotor2" type="hinge" axis="0 0 1"/>
        <inertial pos="0 0 0" mass="1" diaginertia="{Jr!r} {Jr!r} {Jr!r}"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="belt" stiffness="{c.belt_stiffness_Nm_per_rad!r}" damping="{c.belt_damping_Nms_per_rad!r}"
           springlength="{twist0!r}">
      <joint joint="rotor2" coef="1"/>
      <joint joint="elbow" coef="-1"/>
    </fixed>
  </tendon>
</mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    return model, mujoco.MjData(model), np


def mujoco_throw(model, data, np, n_samples: int, steps_per_sample: int, Ts: float, q0, config):
    """n_samples chunks of steps_per_sample RK4 steps, the torques of a PD law with gravity
    feed-forward on the motor encoders (theta1, phi_m2) following a ramp of 2 and 3 rad/s (the
    arm swings up through about 1.5 rad), set in Python before each chunk as the master sets the
    controller's torque."""
    import mujoco
    from plant import rigid_parameters
    rp = rigid_parameters(config)
    mujoco.mj_resetData(model, data)
    data.qpos[:] = (q0[0], q0[1] - q0[0], q0[1] - q0[0])
    kp, kd = 20.0, 0.5
    for k in range(n_samples):
        t = k * Ts
        q, v = data.qpos, data.qvel
        th1, phi = q[0], q[0] + q[2]
        w1, wp = v[0], v[0] + v[2]
        r1, r2 = q0[0] + 2.0 * t, q0[1] + 3.0 * t
        tau1 = kp * (r1 - th1) + kd * (2.0 - w1) + rp["Mg1"] * math.cos(th1)
        tau2 = kp * (r2 - phi) + kd * (3.0 - wp) + rp["Mg2"] * math.cos(phi)
        data.qfrc_applied[:] = (tau1 + tau2, 0.0, tau2)
        mujoco.mj_step(model, data, nstep=steps_per_sample)
    if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
        raise RuntimeError("the MuJoCo arm went unstable")
    return data


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=25)
    args = ap.parse_args()
    import plant as plant_pkg
    scenario = load_scenario()
    params = scenario.controller_parameters(PRESETS["proposed"])
    no_bank = dict(params, belt_identify=0)     # where the time goes: the belt bank's share
    try:
        import mujoco  # noqa: F401
        have_mujoco = True
    except ImportError:
        have_mujoco = False
    with ControllerFMU(controller_fmu()) as controller:
        plant = make_plant(scenario, None, None)
        ref = master.run_throw(controller, plant, params)
        n_steps = plant._n                      # internal steps of the co-simulated throw
        tau = list(zip(ref.column("tau1"), ref.column("tau2")))
        rel = [bool(x) for x in ref.column("release")]
        delay = [float(x) for x in ref.column("release_delay")]
        Ts = controller.Ts
        h = plant.numerics.internal_step_s
        m = plant.numerics.steps_per_sample
        q0 = (params["theta1_0"], params["theta2_0"])

        def integration_alone():
            plant.reset(q0=q0)
            plant._advance(n_steps)

        def plant_alone():
            plant.reset(q0=q0)
            for k in range(len(tau)):
                plant.sensors()
                plant.step(tau[k], rel[k], Ts, release_delay=delay[k])
                if plant.flight_result().status not in ("held", "pending"):
                    break

        def plant_alone_in_solver():
            plant.reset(q0=q0)
            u = [(float(a), float(b), r, d) for (a, b), r, d in zip(tau, rel, delay)]
            status = plant.flight_result

            def on_sample(k):
                if k and status().status not in ("held", "pending"):
                    return None
                plant.sensors()
                return u[k]
            plant.run_samples(len(u), on_sample, Ts)

        def cosim(record, in_solver=None):
            return lambda: master.run_throw(controller, plant, params, record=record, in_solver=in_solver)

        cases = {"Exudyn integration alone (1 SolveSteps)": integration_alone,
                 "plant alone (replayed torques, per sample)": plant_alone,
                 "plant alone (replayed torques, one solver call)": plant_alone_in_solver,
                 "co-simulated throw, no trace": cosim(False),
                 "co-simulated throw, no trace, belt_identify = 0": lambda: master.run_throw(
                     controller, plant, no_bank, record=False),
                 "co-simulated throw, no trace, per-sample master": cosim(False, False),
                 "co-simulated throw, full trace": cosim(True)}
        if have_mujoco:
            mj = mujoco_arm(plant, h)
            mj_viscous = mujoco_arm(plant, h, coulomb=False)
            cases[MJ] = lambda: mujoco_throw(*mj, len(tau), m, Ts, q0, plant.config)
            cases[MJ_VISCOUS] = lambda: mujoco_throw(*mj_viscous, len(tau), m, Ts, q0, plant.config)
        cpu = {name: [] for name in cases}
        wall = {name: [] for name in cases}
        for fn in cases.values():
            fn()  # warm-up
        for _ in range(args.runs):
            for name, fn in cases.items():
                w0, c0 = time.perf_counter(), time.thread_time()
                fn()
                c1, w1 = time.thread_time(), time.perf_counter()
                cpu[name].append(c1 - c0)
                wall[name].append(w1 - w0)
        med_c = {name: statistics.median(r) for name, r in cpu.items()}
        med_w = {name: statistics.median(r) for name, r in wall.items()}
    base = "Exudyn integration alone (1 SolveSteps)"
    print(f"one throw: {len(tau)} samples of {Ts * 1e3:.0f} ms, {n_steps} internal RK4 steps of "
          f"{h * 1e3:.3g} ms, Exudyn module {plant_pkg.EXUDYN_MODULE}, medians of {args.runs} "
          f"interleaved runs (CPU time of this thread; wall time in brackets)")
    for name in cases:
        print(f"  {name:50s} {med_c[name] * 1e3:7.2f} ms ({med_w[name] * 1e3:6.2f})   "
              f"ratio to integration alone {med_c[name] / med_c[base]:5.2f} ({med_w[name] / med_w[base]:4.2f})")
    cs = "co-simulated throw, no trace"
    print(f"co-simulated throw / Exudyn's integration alone: {med_c[cs] / med_c[base]:.2f} (goal <= 1.25)")
    if have_mujoco:
        print(f"co-simulated throw / the MuJoCo arm: {med_c[cs] / med_c[MJ]:.2f} with its Coulomb friction, "
              f"{med_c[cs] / med_c[MJ_VISCOUS]:.2f} without (goal <= 1.0); Exudyn's integration alone / "
              f"MuJoCo: {med_c[base] / med_c[MJ]:.2f}, {med_c[base] / med_c[MJ_VISCOUS]:.2f}")
    else:
        print("MuJoCo comparison skipped: mujoco is not installed (pip install mujoco)")


if __name__ == "__main__":
    main()
