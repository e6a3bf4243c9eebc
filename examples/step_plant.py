"""Step the plant alone (no controller FMU): swing the arm with a PD law on the motor encoders,
open the hand at 0.12 s and fly the object to the plane of the mark x = -2 m.

    python examples/step_plant.py
"""
from plant import ArmPlant, PlantConfig, rigid_parameters

config = PlantConfig()                        # the paper's robot; every field is documented in plant/README.md
plant = ArmPlant(config)
plant.reset(q0=(0.0, 0.0))                    # at rest, absolute link angles in rad, the object held
p = rigid_parameters(config)                  # the paper's nine rigid-model parameters of this robot
Ts = config.sample_period_s
target = (2.0, 2.8)                           # rad: a swing up and back, link 2 ahead
for k in range(int(0.6 / Ts)):
    th1, th2, w1, w2 = plant.sensors()        # the motor encoders at t_k
    tau1 = 30.0 * (target[0] - th1) - 3.0 * w1 + p["Mg1"] * 0.9
    tau2 = 15.0 * (target[1] - th2) - 1.5 * w2 + p["Mg2"] * 0.5
    plant.step((tau1, tau2), release=k * Ts >= 0.12)   # torques held over [t_k, t_k + Ts)
    if plant.flight_result().status not in ("held", "pending"):
        break
flight = plant.finish_flight()                # on with zero torque until the flight has an outcome
s = plant.state()
print(f"{plant.numerics.describe()}")
print(f"t = {plant.t:.3f} s, arm at ({s.theta1:.3f}, {s.theta2:.3f}) rad, belt twist {s.belt_twist * 1e3:.2f} mrad")
print(f"flight: {flight.status} at x = {flight.end_x:.3f} m, y = {flight.end_y:.3f} m"
      + (f", target error {flight.target_error:+.3f} m" if flight.hit else ""))
