"""Drive the controller FMU with plain fmpy, the plant from plant/ (what cosim.master.run_throw
does, written out, the landing included): the FMU's start values are the paper scenario.
    cosim build --fmi 2 && python examples/drive_controller_fmu.py [fmus/ThrowController.fmu]
"""
import sys

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from plant import ArmPlant, PlantConfig

fmu = sys.argv[1] if len(sys.argv) > 1 else "fmus/ThrowController.fmu"
md = read_model_description(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
ctl = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier)
ctl.instantiate()
ctl.setupExperiment(startTime=0.0)
ctl.enterInitializationMode()
ctl.setReal([vr["KD1"]], [2.0])                      # any parameter by name, before exitInitializationMode
ctl.exitInitializationMode()                         # the FMU plans the throw here
Ts, t_plan = ctl.getReal([vr["Ts"], vr["t_r_plan"]])
plant = ArmPlant(PlantConfig(release_latency_s=0.002))  # the paper robot; its solenoid opens in 2 ms
plant.reset(q0=(0.0, 0.0))
inputs = [vr[n] for n in ("theta1_m", "theta2_m", "omega1_m", "omega2_m")]
for k in range(int(2.0 / Ts)):
    ctl.setReal(inputs, list(plant.sensors()))       # the encoders at t_k
    ctl.doStep(currentCommunicationPoint=k * Ts, communicationStepSize=Ts)
    tau1, tau2, delay = ctl.getReal([vr["tau1"], vr["tau2"], vr["release_delay"]])
    plant.step((tau1, tau2), release=ctl.getBoolean([vr["release"]])[0], release_delay=delay)  # over [t_k, t_k+1)
    if plant.flight_result().status not in ("held", "pending"):
        break
flight = plant.finish_flight()
ctl.setReal([vr["target_error"]], [flight.target_error if flight.hit else 0.0])  # the landing (a camera at the
ctl.setBoolean([vr["hit"]], [flight.hit])                # mark); one more sample learns from it (design.md 10)
ctl.doStep(currentCommunicationPoint=(k + 1) * Ts, communicationStepSize=Ts)
t_release, e_pred, bias = ctl.getReal([vr["t_release"], vr["e_y_pred"], vr["landing_bias"]])
ctl.terminate()
ctl.freeInstance()
print(f"released {t_release + delay:.4f} s (plan {t_plan:.3f}), e {flight.target_error:+.4f} m (predicted {e_pred:+.4f}), "
      f"learnt bias {bias:+.4f} m: {flight.status}")
