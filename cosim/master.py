"""The co-simulation master: steps the controller FMU and the Exudyn plant at the sample period.

Call order per sample k (t_k = k * Ts), see docs/design.md section 1:

1. ``plant.sensors()``                      measured motor angles and rates at t_k
2. ``setReal(theta1_m, theta2_m, omega1_m, omega2_m[, theta2_l])``
3. ``doStep(t_k, Ts)``                      the controller samples them and computes sample k
4. ``getReal(tau1, tau2[, release_delay])``, ``getBoolean(release)``
5. ``plant.step(tau, release, Ts, release_delay)``   torque held over [t_k, t_k+1); the hand is
                                            commanded open at t_k + release_delay

An FMU with the input ``theta2_l`` (a link-side encoder on link 2) gets the plant's true link-2
angle there (an ideal encoder); one without ``release_delay`` releases at the sample.

So the torque over [t_k, t_k+1) comes from the measurements at t_k (Gauss-Seidel, no extra delay).

For a plant with ``run_samples`` (ArmPlant) the same calls are made from inside its solver
(run_throw_in_solver: one SolveSteps call for the throw, 1-4 in its post-step function at t_k, 5
the solver's own steps), bit for bit the same throw; any other plant is stepped sample by sample.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from cosim.controller_fmu import ESTIMATES, INPUTS, ControllerError, ControllerFMU, ThrowRefused
from cosim.trace import PLANT_COLUMNS, ThrowResult, _plant_row


def run_throw(controller: ControllerFMU, plant, parameters: dict, *, t_max: float = 2.0,
              record: bool = True, in_solver: bool | None = None) -> ThrowResult:
    """Co-simulate one throw from rest until the object's flight has an outcome (it crosses the
    mark plane, lands or flies away) or t_max; then the object is flown out with the arm unpowered
    if it is still in the air. `parameters` are the controller FMU's (by name).
    in_solver: None (default) samples the controller from inside the plant's solver when the
    plant offers it (`run_samples`, the Exudyn plant ArmPlant: run_throw_in_solver, the same
    result bit for bit), False steps the plant sample by sample (any plant, plant/README.md)."""
    if in_solver or (in_solver is None and hasattr(plant, "run_samples")):
        if not hasattr(plant, "run_samples"):
            raise TypeError(f"run_throw: in_solver=True needs a plant with run_samples (ArmPlant); "
                            f"{type(plant).__name__} has none (in_solver=None or False steps it per sample)")
        return run_throw_in_solver(controller, plant, parameters, t_max=t_max, record=record)
    q0 = (float(parameters.get("theta1_0", 0.0)), float(parameters.get("theta2_0", 0.0)))
    plant.reset(q0=q0)
    try:
        controller.start_throw(parameters, plant.sensors())
    except ControllerError as exc:
        raise ThrowRefused(str(exc)) from None
    Ts = controller.Ts
    n_max = int(math.floor(t_max / Ts + 1e-9))
    out_names = controller.output_names
    columns = ["time", "plant_time", *INPUTS, *out_names, *[c for c, _ in PLANT_COLUMNS]]
    units = ["s", "s", "rad", "rad", "rad/s", "rad/s",
             *[controller.variables[n].unit or "" for n in out_names], *[u for _, u in PLANT_COLUMNS]]
    data = np.full((n_max if record else 0, len(columns)), np.nan)
    a, b = 6, 6 + len(out_names)       # the controller outputs' columns
    released_at = math.nan
    link_encoder = controller.has_link_input and int(parameters.get("link_state_source", 0)) == 2
    n = 0
    for k in range(n_max):
        t = k * Ts
        y = plant.sensors()
        tau1, tau2, release, delay = controller.sample(t, y, plant.state().theta2 if link_encoder else 0.0)
        if release and math.isnan(released_at):
            released_at = t + delay
        if record:
            row = data[k]
            row[0], row[1], row[2:6] = t, plant.t, y
            controller.outputs(into=row[a:b])
            row[b:] = _plant_row(plant.state())
        n = k + 1
        plant.step((tau1, tau2), release, Ts, release_delay=delay)
        if plant.flight_result().status not in ("held", "pending"):
            break
    flight = plant.flight_result()
    if flight.status in ("held", "pending"):
        flight = plant.finish_flight()
    est = dict(zip(ESTIMATES, controller.get(ESTIMATES)))
    e_pred, t_plan, n_sat = controller.get(["e_y_pred", "t_r_plan", "sat_count"])
    target = flight.target_error if flight.target_error is not None else math.nan
    return ThrowResult(columns=columns, units=units, data=data[:n] if record else data,
                       release_time=released_at, predicted_error=e_pred, target_error=target,
                       flight=_as_dict(flight), final_estimates=est, planned_release_time=t_plan,
                       log=list(controller.messages), saturated_samples=int(n_sat))


def _as_dict(flight) -> dict:
    d = dataclasses.asdict(flight)
    d["status"] = flight.status
    return d


def run_throw_in_solver(controller: ControllerFMU, plant, parameters: dict, *, t_max: float = 2.0,
                        record: bool = True) -> ThrowResult:
    """run_throw with the samples taken from inside the plant's solver: one `plant.run_samples`
    call integrates the whole throw and calls back at each sample's start, where the master
    does what run_throw's loop does, in its order (sensors -> setReal -> doStep -> getReal /
    getBoolean -> the chunk with that torque and release). The same result as run_throw with
    in_solver=False, bit for bit (tests/cosim/test_master_in_solver.py)."""
    q0 = (float(parameters.get("theta1_0", 0.0)), float(parameters.get("theta2_0", 0.0)))
    plant.reset(q0=q0)
    try:
        controller.start_throw(parameters, plant.sensors())
    except ControllerError as exc:
        raise ThrowRefused(str(exc)) from None
    Ts = controller.Ts
    n_max = int(math.floor(t_max / Ts + 1e-9))
    out_names = controller.output_names
    columns = ["time", "plant_time", *INPUTS, *out_names, *[c for c, _ in PLANT_COLUMNS]]
    units = ["s", "s", "rad", "rad", "rad/s", "rad/s",
             *[controller.variables[n].unit or "" for n in out_names], *[u for _, u in PLANT_COLUMNS]]
    data = np.full((n_max if record else 0, len(columns)), np.nan)
    a, b = 6, 6 + len(out_names)       # the controller outputs' columns
    link_encoder = controller.has_link_input and int(parameters.get("link_state_source", 0)) == 2
    sample, sensors, flight_result = controller.sampler(), plant.sensors, plant.flight_result
    released = [math.nan]

    def on_sample(k):
        if k and flight_result().status not in ("held", "pending"):
            return None
        t = k * Ts
        y = sensors()
        u = sample(t, y, plant.state().theta2 if link_encoder else 0.0)
        if u[2] and released[0] != released[0]:
            released[0] = t + u[3]
        if record:
            row = data[k]
            row[0], row[1], row[2:6] = t, plant.t, y
            controller.outputs(into=row[a:b])
            row[b:] = _plant_row(plant.state())
        return u

    n = plant.run_samples(n_max, on_sample, Ts)
    flight = plant.flight_result()
    if flight.status in ("held", "pending"):
        flight = plant.finish_flight()
    est = dict(zip(ESTIMATES, controller.get(ESTIMATES)))
    e_pred, t_plan, n_sat = controller.get(["e_y_pred", "t_r_plan", "sat_count"])
    target = flight.target_error if flight.target_error is not None else math.nan
    return ThrowResult(columns=columns, units=units, data=data[:n] if record else data,
                       release_time=released[0], predicted_error=e_pred, target_error=target,
                       flight=_as_dict(flight), final_estimates=est, planned_release_time=t_plan,
                       log=list(controller.messages), saturated_samples=int(n_sat))
