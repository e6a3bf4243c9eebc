<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="ThrowController" instantiationToken="{3a8d2b14-d600-4dc2-b06e-d80cbeb1cf5a}"
  description="Adaptive nonlinear compensation with release-time modification for a 2-DOF throwing robot (sampled controller, Ts per parameter)"
  generationTool="hand-written (controller_fmu_src)" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="ThrowController" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true"
    canSerializeFMUState="true" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
    <Unit name="rad/s2"><BaseUnit rad="1" s="-2"/></Unit>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="N.m.s/rad"><BaseUnit kg="1" m="2" s="-1" rad="-1"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="s4/rad2"><BaseUnit s="4" rad="-2"/></Unit>
    <Unit name="1/(N.m)"><BaseUnit kg="-1" m="-2" s="2"/></Unit>
    <Unit name="s2/rad2"><BaseUnit s="2" rad="-2"/></Unit>
    <Unit name="rad2/s4"><BaseUnit rad="2" s="-4"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Planning result, release decisions, window start"/>
    <Category name="logStatusWarning" description="Warnings: saturation, off-grid release time"/>
    <Category name="logStatusError" description="Errors: bad parameters or inputs, illegal calls"/>
    <Category name="logAll" description="Everything"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="1.2" stepSize="0.006"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" description="Simulation time (FMI 3 only: value reference 0 is not in config.h)" unit="s"/>
    <Int32 name="mode" valueReference="1" causality="parameter" variability="fixed" description="Controller: 0 nominal compensator (Eq. 3+5), 1 adaptive (Eq. 11-14), 2 adaptive + release-time modification (Sec. 4)" start="2" min="0" max="2"/>
    <Float64 name="Ts" valueReference="2" causality="parameter" variability="fixed" description="Sample period of the controller" unit="s" start="0.006" min="0"/>
    <Float64 name="l1" valueReference="3" causality="parameter" variability="fixed" description="Length of link 1" unit="m" start="0.304" min="0"/>
    <Float64 name="l2" valueReference="4" causality="parameter" variability="fixed" description="Length of link 2" unit="m" start="0.304" min="0"/>
    <Float64 name="g" valueReference="5" causality="parameter" variability="fixed" description="Gravitational acceleration (along -y)" unit="m/s2" start="9.81" min="0"/>
    <Float64 name="x_e" valueReference="6" causality="parameter" variability="fixed" description="Mark position x" unit="m" start="-2.0"/>
    <Float64 name="y_e" valueReference="7" causality="parameter" variability="fixed" description="Mark position y" unit="m" start="0.5"/>
    <Float64 name="t_t" valueReference="8" causality="parameter" variability="fixed" description="Total task time t_t = t_r + t_f (Eq. 18)" unit="s" start="0.8" min="0"/>
    <Float64 name="t_c" valueReference="9" causality="parameter" variability="fixed" description="Half length of the release stage, t_c = t_r - t_S1 (Eq. 18)" unit="s" start="0.05" min="0"/>
    <Float64 name="T_dec" valueReference="10" causality="parameter" variability="fixed" description="Deceleration stage duration for both joints; 0 = mirror of each acceleration stage" unit="s" start="0.0" min="0"/>
    <Float64 name="theta1_0" valueReference="11" causality="parameter" variability="fixed" description="Initial angle of joint 1 (absolute)" unit="rad" start="0.0"/>
    <Float64 name="theta2_0" valueReference="12" causality="parameter" variability="fixed" description="Initial angle of joint 2 (absolute)" unit="rad" start="0.0"/>
    <Float64 name="x_r" valueReference="13" causality="parameter" variability="fixed" description="Planned release position x" unit="m" start="0.265"/>
    <Float64 name="y_r" valueReference="14" causality="parameter" variability="fixed" description="Planned release position y" unit="m" start="0.54"/>
    <Float64 name="phi1_M12_0" valueReference="15" causality="parameter" variability="fixed" description="Initial estimate of M12 in phi1 (coupling inertia); nominal value in mode 0" unit="kg.m2" start="0.0462"/>
    <Float64 name="phi1_M11_0" valueReference="16" causality="parameter" variability="fixed" description="Initial estimate of M11 (joint 1 inertia); nominal value in mode 0" unit="kg.m2" start="0.1332"/>
    <Float64 name="phi1_Mg1_0" valueReference="17" causality="parameter" variability="fixed" description="Initial estimate of Mg1 (joint 1 gravity torque amplitude); nominal value in mode 0" unit="N.m" start="4.47"/>
    <Float64 name="phi1_D1_0" valueReference="18" causality="parameter" variability="fixed" description="Initial estimate of D1 (joint 1 viscous friction); nominal value in mode 0" unit="N.m.s/rad" start="0.05"/>
    <Float64 name="phi1_F1_0" valueReference="19" causality="parameter" variability="fixed" description="Initial estimate of F1 (joint 1 Coulomb friction); nominal value in mode 0" unit="N.m" start="0.1"/>
    <Float64 name="phi2_M12_0" valueReference="20" causality="parameter" variability="fixed" description="Initial estimate of M12 in phi2 (coupling inertia); nominal value in mode 0" unit="kg.m2" start="0.0462"/>
    <Float64 name="phi2_M22_0" valueReference="21" causality="parameter" variability="fixed" description="Initial estimate of M22 (joint 2 inertia); nominal value in mode 0" unit="kg.m2" start="0.0408"/>
    <Float64 name="phi2_Mg2_0" valueReference="22" causality="parameter" variability="fixed" description="Initial estimate of Mg2 (joint 2 gravity torque amplitude); nominal value in mode 0" unit="N.m" start="1.49"/>
    <Float64 name="phi2_D2_0" valueReference="23" causality="parameter" variability="fixed" description="Initial estimate of D2 (joint 2 viscous friction, on theta2'-theta1'); nominal value in mode 0" unit="N.m.s/rad" start="0.05"/>
    <Float64 name="phi2_F2_0" valueReference="24" causality="parameter" variability="fixed" description="Initial estimate of F2 (joint 2 Coulomb friction, on theta2'-theta1'); nominal value in mode 0" unit="N.m" start="0.1"/>
    <Float64 name="Lambda1" valueReference="25" causality="parameter" variability="fixed" description="Lambda_1 of Eq. 5/12" unit="1/s" start="20.0" min="0"/>
    <Float64 name="Lambda2" valueReference="26" causality="parameter" variability="fixed" description="Lambda_2 of Eq. 5/12" unit="1/s" start="20.0" min="0"/>
    <Float64 name="KD1" valueReference="27" causality="parameter" variability="fixed" description="PD gain K_D1 of Eq. 5/12" unit="N.m.s/rad" start="2.0" min="0"/>
    <Float64 name="KD2" valueReference="28" causality="parameter" variability="fixed" description="PD gain K_D2 of Eq. 5/12" unit="N.m.s/rad" start="1.0" min="0"/>
    <Float64 name="gamma1_M12" valueReference="29" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi1_M12 (Eq. 14, per sample)" unit="s4/rad2" start="0.0001" min="0"/>
    <Float64 name="gamma1_M11" valueReference="30" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi1_M11 (Eq. 14, per sample)" unit="s4/rad2" start="0.0001" min="0"/>
    <Float64 name="gamma1_Mg1" valueReference="31" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi1_Mg1 (Eq. 14, per sample)" unit="1/(N.m)" start="0.01" min="0"/>
    <Float64 name="gamma1_D1" valueReference="32" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi1_D1 (Eq. 14, per sample)" unit="s2/rad2" start="0.001" min="0"/>
    <Float64 name="gamma1_F1" valueReference="33" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi1_F1 (Eq. 14, per sample)" unit="1/(N.m)" start="0.001" min="0"/>
    <Float64 name="gamma2_M12" valueReference="34" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi2_M12 (Eq. 14, per sample)" unit="s4/rad2" start="0.0001" min="0"/>
    <Float64 name="gamma2_M22" valueReference="35" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi2_M22 (Eq. 14, per sample)" unit="s4/rad2" start="0.0001" min="0"/>
    <Float64 name="gamma2_Mg2" valueReference="36" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi2_Mg2 (Eq. 14, per sample)" unit="1/(N.m)" start="0.01" min="0"/>
    <Float64 name="gamma2_D2" valueReference="37" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi2_D2 (Eq. 14, per sample)" unit="s2/rad2" start="0.001" min="0"/>
    <Float64 name="gamma2_F2" valueReference="38" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi2_F2 (Eq. 14, per sample)" unit="1/(N.m)" start="0.001" min="0"/>
    <Float64 name="lambda_pen1" valueReference="39" causality="parameter" variability="fixed" description="Penalty weight lambda_1 of Eq. 14 (stable for 0 &lt; (gamma1_M12 lambda_pen1 + gamma2_M12 lambda_pen2)/2 &lt; 2)" unit="rad2/s4" start="1000.0" min="0"/>
    <Float64 name="lambda_pen2" valueReference="40" causality="parameter" variability="fixed" description="Penalty weight lambda_2 of Eq. 14" unit="rad2/s4" start="1000.0" min="0"/>
    <Float64 name="tau_max1" valueReference="41" causality="parameter" variability="fixed" description="Torque limit of joint 1 (output saturation)" unit="N.m" start="40.0" min="0"/>
    <Float64 name="tau_max2" valueReference="42" causality="parameter" variability="fixed" description="Torque limit of joint 2 (output saturation)" unit="N.m" start="20.0" min="0"/>
    <Int32 name="n_est_stop" valueReference="43" causality="parameter" variability="fixed" description="Estimation runs for samples k &lt; k_r_plan - n_est_stop, frozen after" start="5" min="0"/>
    <Int32 name="n_mod_before" valueReference="44" causality="parameter" variability="fixed" description="Release-time modification window starts at k_r_plan - n_mod_before (mode 2)" start="4" min="0"/>
    <Int32 name="n_mod_after" valueReference="45" causality="parameter" variability="fixed" description="Release-time modification window ends at k_r_plan + n_mod_after (mode 2)" start="4" min="0"/>
    <Float64 name="release_latency" valueReference="96" causality="parameter" variability="fixed" description="Release latency the predictor allows for: the object leaves this long after the release sample (0: the paper's predictor, Eq. 20-21)" unit="s" start="0.0" min="0"/>
    <Float64 name="theta1_m" valueReference="46" causality="input" variability="continuous" description="Measured motor angle 1 (= theta1)" unit="rad" start="0.0"/>
    <Float64 name="theta2_m" valueReference="47" causality="input" variability="continuous" description="Measured motor angle 2 (= theta2 through the belt)" unit="rad" start="0.0"/>
    <Float64 name="omega1_m" valueReference="48" causality="input" variability="continuous" description="Measured motor rate 1" unit="rad/s" start="0.0"/>
    <Float64 name="omega2_m" valueReference="49" causality="input" variability="continuous" description="Measured motor rate 2" unit="rad/s" start="0.0"/>
    <Float64 name="tau1" valueReference="50" causality="output" variability="discrete" description="Joint 1 torque after saturation, held over [t_k, t_k+1)" unit="N.m"/>
    <Float64 name="tau2" valueReference="51" causality="output" variability="discrete" description="Joint 2 torque after saturation, held over [t_k, t_k+1)" unit="N.m"/>
    <Boolean name="release" valueReference="52" causality="output" variability="discrete" description="Release command: false until the release sample, true from then on (rises exactly once)"/>
    <Float64 name="qd1" valueReference="53" causality="output" variability="discrete" description="Reference angle of joint 1 at t_k" unit="rad"/>
    <Float64 name="qd2" valueReference="54" causality="output" variability="discrete" description="Reference angle of joint 2 at t_k" unit="rad"/>
    <Float64 name="qd1_dot" valueReference="55" causality="output" variability="discrete" description="Reference rate of joint 1 at t_k" unit="rad/s"/>
    <Float64 name="qd2_dot" valueReference="56" causality="output" variability="discrete" description="Reference rate of joint 2 at t_k" unit="rad/s"/>
    <Float64 name="qd1_ddot" valueReference="57" causality="output" variability="discrete" description="Reference acceleration of joint 1 at t_k" unit="rad/s2"/>
    <Float64 name="qd2_ddot" valueReference="58" causality="output" variability="discrete" description="Reference acceleration of joint 2 at t_k" unit="rad/s2"/>
    <Float64 name="e1" valueReference="59" causality="output" variability="discrete" description="Angle error e1 = qd1 - theta1_m" unit="rad"/>
    <Float64 name="e2" valueReference="60" causality="output" variability="discrete" description="Angle error e2 = qd2 - theta2_m" unit="rad"/>
    <Float64 name="e1_dot" valueReference="61" causality="output" variability="discrete" description="Rate error qd1_dot - omega1_m" unit="rad/s"/>
    <Float64 name="e2_dot" valueReference="62" causality="output" variability="discrete" description="Rate error qd2_dot - omega2_m" unit="rad/s"/>
    <Float64 name="tau_f1" valueReference="63" causality="output" variability="discrete" description="PD part tau_f1 = KD1 (e1_dot + Lambda1 e1) (Eq. 12)" unit="N.m"/>
    <Float64 name="tau_f2" valueReference="64" causality="output" variability="discrete" description="PD part tau_f2 = KD2 (e2_dot + Lambda2 e2) (Eq. 12)" unit="N.m"/>
    <Float64 name="phi1_M12" valueReference="65" causality="output" variability="discrete" description="Current estimate of M12 in phi1 (coupling inertia)" unit="kg.m2"/>
    <Float64 name="phi1_M11" valueReference="66" causality="output" variability="discrete" description="Current estimate of M11 (joint 1 inertia)" unit="kg.m2"/>
    <Float64 name="phi1_Mg1" valueReference="67" causality="output" variability="discrete" description="Current estimate of Mg1 (joint 1 gravity torque amplitude)" unit="N.m"/>
    <Float64 name="phi1_D1" valueReference="68" causality="output" variability="discrete" description="Current estimate of D1 (joint 1 viscous friction)" unit="N.m.s/rad"/>
    <Float64 name="phi1_F1" valueReference="69" causality="output" variability="discrete" description="Current estimate of F1 (joint 1 Coulomb friction)" unit="N.m"/>
    <Float64 name="phi2_M12" valueReference="70" causality="output" variability="discrete" description="Current estimate of M12 in phi2 (coupling inertia)" unit="kg.m2"/>
    <Float64 name="phi2_M22" valueReference="71" causality="output" variability="discrete" description="Current estimate of M22 (joint 2 inertia)" unit="kg.m2"/>
    <Float64 name="phi2_Mg2" valueReference="72" causality="output" variability="discrete" description="Current estimate of Mg2 (joint 2 gravity torque amplitude)" unit="N.m"/>
    <Float64 name="phi2_D2" valueReference="73" causality="output" variability="discrete" description="Current estimate of D2 (joint 2 viscous friction, on theta2'-theta1')" unit="N.m.s/rad"/>
    <Float64 name="phi2_F2" valueReference="74" causality="output" variability="discrete" description="Current estimate of F2 (joint 2 Coulomb friction, on theta2'-theta1')" unit="N.m"/>
    <Float64 name="e_y_pred" valueReference="75" causality="output" variability="discrete" description="Predicted target error of the chosen release candidate (Eq. 21); frozen at release; 0 before the first prediction" unit="m"/>
    <Float64 name="t_R" valueReference="76" causality="output" variability="discrete" description="Current release time (startTime + n Ts of the chosen candidate; the planned sample before the window)" unit="s"/>
    <Int32 name="stage" valueReference="77" causality="output" variability="discrete" description="Reference stage: 0 rest before any joint starts, 1 acceleration (until t_S1), 2 release stage (t_S1 .. t_S2), 3 deceleration (until the last joint stops), 4 hold"/>
    <Boolean name="saturated" valueReference="78" causality="output" variability="discrete" description="A torque was saturated at this sample"/>
    <Int32 name="sat_count" valueReference="79" causality="output" variability="discrete" description="Number of samples with saturation since start of the throw"/>
    <Boolean name="estimating" valueReference="80" causality="output" variability="discrete" description="Estimates were updated at this sample (Eq. 14)"/>
    <Float64 name="t_release" valueReference="81" causality="output" variability="discrete" description="Time of the release edge; -1 before" unit="s"/>
    <Float64 name="t_r_plan" valueReference="82" causality="calculatedParameter" variability="fixed" description="Planned release time t_r = t_t - t_f (relative to startTime)" unit="s"/>
    <Float64 name="t_f_plan" valueReference="83" causality="calculatedParameter" variability="fixed" description="Planned flight time t_f (Eq. 18)" unit="s"/>
    <Float64 name="theta1_r" valueReference="84" causality="calculatedParameter" variability="fixed" description="Release angle of joint 1 (inverse kinematics, theta1 &gt;= theta2)" unit="rad"/>
    <Float64 name="theta2_r" valueReference="85" causality="calculatedParameter" variability="fixed" description="Release angle of joint 2" unit="rad"/>
    <Float64 name="omega1_r" valueReference="86" causality="calculatedParameter" variability="fixed" description="Release rate of joint 1 (Eq. 17 + inverse Jacobian)" unit="rad/s"/>
    <Float64 name="omega2_r" valueReference="87" causality="calculatedParameter" variability="fixed" description="Release rate of joint 2" unit="rad/s"/>
    <Float64 name="t_S1" valueReference="88" causality="calculatedParameter" variability="fixed" description="End of the acceleration stage (both joints)" unit="s"/>
    <Float64 name="t_S2" valueReference="89" causality="calculatedParameter" variability="fixed" description="End of the release stage t_r + t_c" unit="s"/>
    <Float64 name="t_start1" valueReference="90" causality="calculatedParameter" variability="fixed" description="Start of motion of joint 1" unit="s"/>
    <Float64 name="t_start2" valueReference="91" causality="calculatedParameter" variability="fixed" description="Start of motion of joint 2" unit="s"/>
    <Int32 name="k_r_plan" valueReference="92" causality="calculatedParameter" variability="fixed" description="Planned release sample round(t_r_plan / Ts)"/>
    <Int32 name="n_solutions" valueReference="93" causality="calculatedParameter" variability="fixed" description="Number of valid solutions t_f of Eq. 18 (the one with smallest max joint speed is used)"/>
    <Float64 name="tau_plan_max1" valueReference="94" causality="calculatedParameter" variability="fixed" description="Max |tau1| of the planned trajectory with the initial estimates (Eq. 3)" unit="N.m"/>
    <Float64 name="tau_plan_max2" valueReference="95" causality="calculatedParameter" variability="fixed" description="Max |tau2| of the planned trajectory with the initial estimates (Eq. 3)" unit="N.m"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="50"/>
    <Output valueReference="51"/>
    <Output valueReference="52"/>
    <Output valueReference="53"/>
    <Output valueReference="54"/>
    <Output valueReference="55"/>
    <Output valueReference="56"/>
    <Output valueReference="57"/>
    <Output valueReference="58"/>
    <Output valueReference="59"/>
    <Output valueReference="60"/>
    <Output valueReference="61"/>
    <Output valueReference="62"/>
    <Output valueReference="63"/>
    <Output valueReference="64"/>
    <Output valueReference="65"/>
    <Output valueReference="66"/>
    <Output valueReference="67"/>
    <Output valueReference="68"/>
    <Output valueReference="69"/>
    <Output valueReference="70"/>
    <Output valueReference="71"/>
    <Output valueReference="72"/>
    <Output valueReference="73"/>
    <Output valueReference="74"/>
    <Output valueReference="75"/>
    <Output valueReference="76"/>
    <Output valueReference="77"/>
    <Output valueReference="78"/>
    <Output valueReference="79"/>
    <Output valueReference="80"/>
    <Output valueReference="81"/>
    <InitialUnknown valueReference="50"/>
    <InitialUnknown valueReference="51"/>
    <InitialUnknown valueReference="52"/>
    <InitialUnknown valueReference="53"/>
    <InitialUnknown valueReference="54"/>
    <InitialUnknown valueReference="55"/>
    <InitialUnknown valueReference="56"/>
    <InitialUnknown valueReference="57"/>
    <InitialUnknown valueReference="58"/>
    <InitialUnknown valueReference="59"/>
    <InitialUnknown valueReference="60"/>
    <InitialUnknown valueReference="61"/>
    <InitialUnknown valueReference="62"/>
    <InitialUnknown valueReference="63"/>
    <InitialUnknown valueReference="64"/>
    <InitialUnknown valueReference="65"/>
    <InitialUnknown valueReference="66"/>
    <InitialUnknown valueReference="67"/>
    <InitialUnknown valueReference="68"/>
    <InitialUnknown valueReference="69"/>
    <InitialUnknown valueReference="70"/>
    <InitialUnknown valueReference="71"/>
    <InitialUnknown valueReference="72"/>
    <InitialUnknown valueReference="73"/>
    <InitialUnknown valueReference="74"/>
    <InitialUnknown valueReference="75"/>
    <InitialUnknown valueReference="76"/>
    <InitialUnknown valueReference="77"/>
    <InitialUnknown valueReference="78"/>
    <InitialUnknown valueReference="79"/>
    <InitialUnknown valueReference="80"/>
    <InitialUnknown valueReference="81"/>
    <InitialUnknown valueReference="82"/>
    <InitialUnknown valueReference="83"/>
    <InitialUnknown valueReference="84"/>
    <InitialUnknown valueReference="85"/>
    <InitialUnknown valueReference="86"/>
    <InitialUnknown valueReference="87"/>
    <InitialUnknown valueReference="88"/>
    <InitialUnknown valueReference="89"/>
    <InitialUnknown valueReference="90"/>
    <InitialUnknown valueReference="91"/>
    <InitialUnknown valueReference="92"/>
    <InitialUnknown valueReference="93"/>
    <InitialUnknown valueReference="94"/>
    <InitialUnknown valueReference="95"/>
  </ModelStructure>
</fmiModelDescription>
