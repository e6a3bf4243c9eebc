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
(run_throw's in-solver path: one SolveSteps call for the throw, 1-4 in its post-step function at t_k, 5
the solver's own steps), bit for bit the same throw; any other plant is stepped sample by sample.

The landing (an FMU with the inputs ``target_error`` and ``hit``, docs/design.md section 10): the
loop ends once the flight has an outcome (the object flown out if it is still in the air); then

6. ``setReal(target_error)``, ``setBoolean(hit)``   the plant's y_e - y_hit and whether it crossed
                                            the mark's plane (a camera at the mark)
7. ``doStep(t_n, Ts)``                      one more sample: the FMU learns from the landing
8. ``getReal/getInteger/getBoolean(landing_*, e_y_pred_sd, trust_flags)``

The outcome of the throw (its trace, e_y_pred, the estimates, sat_count) is read before step 6;
`carried` gives the next throw's parameters (the estimates and the learnt landing state).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from cosim.controller_fmu import CARRIED, ESTIMATES, INPUTS, ControllerError, ControllerFMU, ThrowRefused
from cosim.scenario import check_number
from cosim.trace import PLANT_COLUMNS, ThrowResult, _plant_row


T_MAX_RANGE = (0.1, 60.0)     # s, as [experiment] t_max: the samples (and a trace's rows) are bounded


def run_throw(controller: ControllerFMU, plant, parameters: dict, *, t_max: float = 2.0,
              record: bool = True, in_solver: bool | None = None) -> ThrowResult:
    """Co-simulate one throw from rest until the object's flight has an outcome (it crosses the
    mark plane, lands or flies away) or t_max; then the object is flown out with the arm unpowered
    if it is still in the air, and an FMU with landing feedback is told where it landed. A throw
    the controller has not released by t_max ends with the flight status "not released" (no
    flight is made up for it). `parameters` are the controller FMU's (by name); t_max is in
    T_MAX_RANGE (a ValueError names it otherwise).
    in_solver: None (default) samples the controller from inside the plant's solver when the
    plant offers it (`run_samples`, the Exudyn plant ArmPlant: the same result bit for bit),
    False steps the plant sample by sample (any plant, plant/README.md)."""
    problem = check_number("t_max [s]", t_max, *T_MAX_RANGE)
    if problem:
        raise ValueError(problem)
    if not isinstance(parameters, dict):
        raise ValueError(f"parameters must be a dict name -> value, not {type(parameters).__name__}")
    if in_solver and not hasattr(plant, "run_samples"):
        raise TypeError(f"run_throw: in_solver=True needs a plant with run_samples (ArmPlant); "
                        f"{type(plant).__name__} has none (in_solver=None or False steps it per sample)")
    th = _Throw(controller, plant, parameters, t_max, record)
    if in_solver or (in_solver is None and hasattr(plant, "run_samples")):
        n = th.in_solver()
    else:
        n = th.per_sample()
    return th.finish(n)


class _Throw:
    """One throw's set-up, its per-sample work (the call order of the module docstring) and its
    end; run_throw drives it sample by sample or from inside the plant's solver."""

    def __init__(self, controller: ControllerFMU, plant, parameters: dict, t_max: float, record: bool):
        q0 = (float(parameters.get("theta1_0", 0.0)), float(parameters.get("theta2_0", 0.0)))
        plant.reset(q0=q0)
        try:
            controller.start_throw(parameters, plant.sensors())
        except ControllerError as exc:
            raise ThrowRefused(str(exc)) from None
        self.controller, self.plant, self.record = controller, plant, record
        self.Ts = controller.Ts
        self.n_max = int(math.floor(t_max / self.Ts + 1e-9))
        out_names = controller.output_names
        self.columns = ["time", "plant_time", *INPUTS, *out_names, *[c for c, _ in PLANT_COLUMNS]]
        self.units = ["s", "s", "rad", "rad", "rad/s", "rad/s",
                      *[controller.variables[n].unit or "" for n in out_names], *[u for _, u in PLANT_COLUMNS]]
        self.data = np.full((self.n_max if record else 0, len(self.columns)), np.nan)
        self.a, self.b = 6, 6 + len(out_names)       # the controller outputs' columns
        self.link_encoder = controller.has_link_input and int(parameters.get("link_state_source", 0)) == 2
        self.released_at = math.nan

    def _record(self, k: int, t: float, y) -> None:
        row = self.data[k]
        row[0], row[1], row[2:6] = t, self.plant.t, y
        self.controller.outputs(into=row[self.a:self.b])
        row[self.b:] = _plant_row(self.plant.state())

    def _link(self) -> float:
        return self.plant.state().theta2 if self.link_encoder else 0.0

    def per_sample(self) -> int:
        """Steps 1-5 for every sample; returns the samples done."""
        controller, plant, Ts = self.controller, self.plant, self.Ts
        n = 0
        for k in range(self.n_max):
            t = k * Ts
            y = plant.sensors()
            tau1, tau2, release, delay = controller.sample(t, y, self._link())
            if release and math.isnan(self.released_at):
                self.released_at = t + delay
            if self.record:
                self._record(k, t, y)
            n = k + 1
            plant.step((tau1, tau2), release, Ts, release_delay=delay)
            if plant.flight_result().status not in ("held", "pending"):
                break
        return n

    def in_solver(self) -> int:
        """Steps 1-4 in the plant solver's post-step function at t_k, 5 the solver's own steps
        (one run_samples call for the throw); returns the samples done."""
        sample, sensors, flight_result = self.controller.sampler(), self.plant.sensors, self.plant.flight_result
        Ts, record, link = self.Ts, self.record, self._link if self.link_encoder else None

        def on_sample(k):
            if k and flight_result().status not in ("held", "pending"):
                return None
            t = k * Ts
            y = sensors()
            u = sample(t, y, link()) if link else sample(t, y)
            if u[2] and self.released_at != self.released_at:
                self.released_at = t + u[3]
            if record:
                self._record(k, t, y)
            return u

        return self.plant.run_samples(self.n_max, on_sample, Ts)

    def finish(self, n: int) -> ThrowResult:
        """The flight flown out, the outcome read, then steps 6-8 (the landing)."""
        controller, plant = self.controller, self.plant
        flight = plant.flight_result()
        if flight.status == "held" and flight.release_command_time is None:
            # t_max came before the controller's release: the object is still in the hand
            flight = dataclasses.replace(flight, status="not released")
        elif flight.status in ("held", "pending"):
            flight = plant.finish_flight()
        est = dict(zip(ESTIMATES, controller.get(ESTIMATES)))
        e_pred, t_plan, n_sat = controller.get(["e_y_pred", "t_r_plan", "sat_count"])
        target = flight.target_error if flight.target_error is not None else math.nan
        landing = {}
        if controller.has_landing:
            hit = flight.status == "hit"
            landing = controller.land(n * self.Ts, plant.sensors(), hit, target if hit else 0.0, self._link())
        return ThrowResult(columns=self.columns, units=self.units, data=self.data[:n] if self.record else self.data,
                           release_time=self.released_at, predicted_error=e_pred, target_error=target,
                           flight=_as_dict(flight), final_estimates=est, planned_release_time=t_plan,
                           log=list(controller.messages), saturated_samples=int(n_sat), landing=landing)


def carried(result: ThrowResult, estimates: bool = True) -> dict:
    """The parameters the next throw starts from: the final estimates (phi*_0; not with
    `estimates` False, as for the nominal compensator) and the learnt landing state
    (landing_*_0, when the FMU has landing feedback) and the sensing check's finding
    (coarse_sensing_0)."""
    out = {f"{k}_0": v for k, v in result.final_estimates.items()} if estimates else {}
    out.update({f"{k}_0": result.landing[k] for k in CARRIED if k in result.landing})
    return out


def _as_dict(flight) -> dict:
    # the fields as they are (numbers, None, the release state's tuple of floats): equal to
    # dataclasses.asdict's, without its recursive deep copy of every value
    d = {f.name: getattr(flight, f.name) for f in dataclasses.fields(flight)}
    d["status"] = flight.status
    return d
