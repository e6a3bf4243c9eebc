<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="ThrowController" guid="{36ee09f3-f991-4305-8a36-4b57086b3967}"
  description="Adaptive nonlinear compensation with release-time modification for a 2-DOF throwing robot (sampled controller, Ts per parameter)"
  generationTool="hand-written (controller_fmu_src)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="ThrowController" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true"
    canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true" providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="model.c"/>
      <File name="planner.c"/>
      <File name="control.c"/>
      <File name="predictor.c"/>
      <File name="observer.c"/>
      <File name="linalg.c"/>
      <File name="fmi2Functions.c"/>
    </SourceFiles>
  </CoSimulation>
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
    <!-- 1 --><ScalarVariable name="mode" valueReference="1" causality="parameter" variability="fixed" description="Controller: 0 nominal compensator (Eq. 3+5), 1 adaptive (Eq. 11-14), 2 adaptive + release-time modification (Sec. 4)">
      <Integer start="2" min="0" max="2"/>
    </ScalarVariable>
    <!-- 2 --><ScalarVariable name="Ts" valueReference="2" causality="parameter" variability="fixed" description="Sample period of the controller">
      <Real unit="s" start="0.006" min="0"/>
    </ScalarVariable>
    <!-- 3 --><ScalarVariable name="l1" valueReference="3" causality="parameter" variability="fixed" description="Length of link 1">
      <Real unit="m" start="0.304" min="0"/>
    </ScalarVariable>
    <!-- 4 --><ScalarVariable name="l2" valueReference="4" causality="parameter" variability="fixed" description="Length of link 2">
      <Real unit="m" start="0.304" min="0"/>
    </ScalarVariable>
    <!-- 5 --><ScalarVariable name="g" valueReference="5" causality="parameter" variability="fixed" description="Gravitational acceleration (along -y)">
      <Real unit="m/s2" start="9.81" min="0"/>
    </ScalarVariable>
    <!-- 6 --><ScalarVariable name="x_e" valueReference="6" causality="parameter" variability="fixed" description="Mark position x">
      <Real unit="m" start="-2.0"/>
    </ScalarVariable>
    <!-- 7 --><ScalarVariable name="y_e" valueReference="7" causality="parameter" variability="fixed" description="Mark position y">
      <Real unit="m" start="0.5"/>
    </ScalarVariable>
    <!-- 8 --><ScalarVariable name="t_t" valueReference="8" causality="parameter" variability="fixed" description="Total task time t_t = t_r + t_f (Eq. 18)">
      <Real unit="s" start="0.8" min="0"/>
    </ScalarVariable>
    <!-- 9 --><ScalarVariable name="t_c" valueReference="9" causality="parameter" variability="fixed" description="Half length of the release stage, t_c = t_r - t_S1 (Eq. 18)">
      <Real unit="s" start="0.05" min="0"/>
    </ScalarVariable>
    <!-- 10 --><ScalarVariable name="T_dec" valueReference="10" causality="parameter" variability="fixed" description="Deceleration stage duration for both joints; 0 = mirror of each acceleration stage">
      <Real unit="s" start="0.0" min="0"/>
    </ScalarVariable>
    <!-- 11 --><ScalarVariable name="theta1_0" valueReference="11" causality="parameter" variability="fixed" description="Initial angle of joint 1 (absolute)">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- 12 --><ScalarVariable name="theta2_0" valueReference="12" causality="parameter" variability="fixed" description="Initial angle of joint 2 (absolute)">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- 13 --><ScalarVariable name="x_r" valueReference="13" causality="parameter" variability="fixed" description="Planned release position x">
      <Real unit="m" start="0.265"/>
    </ScalarVariable>
    <!-- 14 --><ScalarVariable name="y_r" valueReference="14" causality="parameter" variability="fixed" description="Planned release position y">
      <Real unit="m" start="0.54"/>
    </ScalarVariable>
    <!-- 15 --><ScalarVariable name="phi1_M12_0" valueReference="15" causality="parameter" variability="fixed" description="Initial estimate of M12 in phi1 (coupling inertia); nominal value in mode 0">
      <Real unit="kg.m2" start="0.0462"/>
    </ScalarVariable>
    <!-- 16 --><ScalarVariable name="phi1_M11_0" valueReference="16" causality="parameter" variability="fixed" description="Initial estimate of M11 (joint 1 inertia); nominal value in mode 0">
      <Real unit="kg.m2" start="0.1332"/>
    </ScalarVariable>
    <!-- 17 --><ScalarVariable name="phi1_Mg1_0" valueReference="17" causality="parameter" variability="fixed" description="Initial estimate of Mg1 (joint 1 gravity torque amplitude); nominal value in mode 0">
      <Real unit="N.m" start="4.47"/>
    </ScalarVariable>
    <!-- 18 --><ScalarVariable name="phi1_D1_0" valueReference="18" causality="parameter" variability="fixed" description="Initial estimate of D1 (joint 1 viscous friction); nominal value in mode 0">
      <Real unit="N.m.s/rad" start="0.05"/>
    </ScalarVariable>
    <!-- 19 --><ScalarVariable name="phi1_F1_0" valueReference="19" causality="parameter" variability="fixed" description="Initial estimate of F1 (joint 1 Coulomb friction); nominal value in mode 0">
      <Real unit="N.m" start="0.1"/>
    </ScalarVariable>
    <!-- 20 --><ScalarVariable name="phi2_M12_0" valueReference="20" causality="parameter" variability="fixed" description="Initial estimate of M12 in phi2 (coupling inertia); nominal value in mode 0">
      <Real unit="kg.m2" start="0.0462"/>
    </ScalarVariable>
    <!-- 21 --><ScalarVariable name="phi2_M22_0" valueReference="21" causality="parameter" variability="fixed" description="Initial estimate of M22 (joint 2 inertia); nominal value in mode 0">
      <Real unit="kg.m2" start="0.0408"/>
    </ScalarVariable>
    <!-- 22 --><ScalarVariable name="phi2_Mg2_0" valueReference="22" causality="parameter" variability="fixed" description="Initial estimate of Mg2 (joint 2 gravity torque amplitude); nominal value in mode 0">
      <Real unit="N.m" start="1.49"/>
    </ScalarVariable>
    <!-- 23 --><ScalarVariable name="phi2_D2_0" valueReference="23" causality="parameter" variability="fixed" description="Initial estimate of D2 (joint 2 viscous friction, on theta2'-theta1'); nominal value in mode 0">
      <Real unit="N.m.s/rad" start="0.05"/>
    </ScalarVariable>
    <!-- 24 --><ScalarVariable name="phi2_F2_0" valueReference="24" causality="parameter" variability="fixed" description="Initial estimate of F2 (joint 2 Coulomb friction, on theta2'-theta1'); nominal value in mode 0">
      <Real unit="N.m" start="0.1"/>
    </ScalarVariable>
    <!-- 25 --><ScalarVariable name="Lambda1" valueReference="25" causality="parameter" variability="fixed" description="Lambda_1 of Eq. 5/12">
      <Real unit="1/s" start="20.0" min="0"/>
    </ScalarVariable>
    <!-- 26 --><ScalarVariable name="Lambda2" valueReference="26" causality="parameter" variability="fixed" description="Lambda_2 of Eq. 5/12">
      <Real unit="1/s" start="20.0" min="0"/>
    </ScalarVariable>
    <!-- 27 --><ScalarVariable name="KD1" valueReference="27" causality="parameter" variability="fixed" description="PD gain K_D1 of Eq. 5/12">
      <Real unit="N.m.s/rad" start="2.0" min="0"/>
    </ScalarVariable>
    <!-- 28 --><ScalarVariable name="KD2" valueReference="28" causality="parameter" variability="fixed" description="PD gain K_D2 of Eq. 5/12">
      <Real unit="N.m.s/rad" start="1.0" min="0"/>
    </ScalarVariable>
    <!-- 29 --><ScalarVariable name="gamma1_M12" valueReference="29" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi1_M12 (Eq. 14, per sample)">
      <Real unit="s4/rad2" start="0.0001" min="0"/>
    </ScalarVariable>
    <!-- 30 --><ScalarVariable name="gamma1_M11" valueReference="30" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi1_M11 (Eq. 14, per sample)">
      <Real unit="s4/rad2" start="0.0001" min="0"/>
    </ScalarVariable>
    <!-- 31 --><ScalarVariable name="gamma1_Mg1" valueReference="31" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi1_Mg1 (Eq. 14, per sample)">
      <Real unit="1/(N.m)" start="0.01" min="0"/>
    </ScalarVariable>
    <!-- 32 --><ScalarVariable name="gamma1_D1" valueReference="32" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi1_D1 (Eq. 14, per sample)">
      <Real unit="s2/rad2" start="0.001" min="0"/>
    </ScalarVariable>
    <!-- 33 --><ScalarVariable name="gamma1_F1" valueReference="33" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi1_F1 (Eq. 14, per sample)">
      <Real unit="1/(N.m)" start="0.001" min="0"/>
    </ScalarVariable>
    <!-- 34 --><ScalarVariable name="gamma2_M12" valueReference="34" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi2_M12 (Eq. 14, per sample)">
      <Real unit="s4/rad2" start="0.0001" min="0"/>
    </ScalarVariable>
    <!-- 35 --><ScalarVariable name="gamma2_M22" valueReference="35" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi2_M22 (Eq. 14, per sample)">
      <Real unit="s4/rad2" start="0.0001" min="0"/>
    </ScalarVariable>
    <!-- 36 --><ScalarVariable name="gamma2_Mg2" valueReference="36" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi2_Mg2 (Eq. 14, per sample)">
      <Real unit="1/(N.m)" start="0.01" min="0"/>
    </ScalarVariable>
    <!-- 37 --><ScalarVariable name="gamma2_D2" valueReference="37" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi2_D2 (Eq. 14, per sample)">
      <Real unit="s2/rad2" start="0.001" min="0"/>
    </ScalarVariable>
    <!-- 38 --><ScalarVariable name="gamma2_F2" valueReference="38" causality="parameter" variability="fixed" description="Adaptation gain Gamma of estimate phi2_F2 (Eq. 14, per sample)">
      <Real unit="1/(N.m)" start="0.001" min="0"/>
    </ScalarVariable>
    <!-- 39 --><ScalarVariable name="lambda_pen1" valueReference="39" causality="parameter" variability="fixed" description="Penalty weight lambda_1 of Eq. 14 (stable for 0 &lt; (gamma1_M12 lambda_pen1 + gamma2_M12 lambda_pen2)/2 &lt; 2)">
      <Real unit="rad2/s4" start="1000.0" min="0"/>
    </ScalarVariable>
    <!-- 40 --><ScalarVariable name="lambda_pen2" valueReference="40" causality="parameter" variability="fixed" description="Penalty weight lambda_2 of Eq. 14">
      <Real unit="rad2/s4" start="1000.0" min="0"/>
    </ScalarVariable>
    <!-- 41 --><ScalarVariable name="tau_max1" valueReference="41" causality="parameter" variability="fixed" description="Torque limit of joint 1 (output saturation)">
      <Real unit="N.m" start="40.0" min="0"/>
    </ScalarVariable>
    <!-- 42 --><ScalarVariable name="tau_max2" valueReference="42" causality="parameter" variability="fixed" description="Torque limit of joint 2 (output saturation)">
      <Real unit="N.m" start="20.0" min="0"/>
    </ScalarVariable>
    <!-- 43 --><ScalarVariable name="n_est_stop" valueReference="43" causality="parameter" variability="fixed" description="Estimation runs for samples k &lt; k_r_plan - n_est_stop, frozen after">
      <Integer start="5" min="0"/>
    </ScalarVariable>
    <!-- 44 --><ScalarVariable name="n_mod_before" valueReference="44" causality="parameter" variability="fixed" description="Release-time modification window starts at k_r_plan - n_mod_before (mode 2)">
      <Integer start="4" min="0"/>
    </ScalarVariable>
    <!-- 45 --><ScalarVariable name="n_mod_after" valueReference="45" causality="parameter" variability="fixed" description="Release-time modification window ends at k_r_plan + n_mod_after (mode 2)">
      <Integer start="4" min="0"/>
    </ScalarVariable>
    <!-- 96 --><ScalarVariable name="release_latency" valueReference="96" causality="parameter" variability="fixed" description="Release latency the predictor allows for: the object leaves this long after the release sample (0: the paper's predictor, Eq. 20-21)">
      <Real unit="s" start="0.0" min="0"/>
    </ScalarVariable>
    <!-- 46 --><ScalarVariable name="theta1_m" valueReference="46" causality="input" variability="continuous" description="Measured motor angle 1 (= theta1)">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- 47 --><ScalarVariable name="theta2_m" valueReference="47" causality="input" variability="continuous" description="Measured motor angle 2 (= theta2 through the belt)">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- 48 --><ScalarVariable name="omega1_m" valueReference="48" causality="input" variability="continuous" description="Measured motor rate 1">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- 49 --><ScalarVariable name="omega2_m" valueReference="49" causality="input" variability="continuous" description="Measured motor rate 2">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- 50 --><ScalarVariable name="tau1" valueReference="50" causality="output" variability="discrete" description="Joint 1 torque after saturation, held over [t_k, t_k+1)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 51 --><ScalarVariable name="tau2" valueReference="51" causality="output" variability="discrete" description="Joint 2 torque after saturation, held over [t_k, t_k+1)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 52 --><ScalarVariable name="release" valueReference="52" causality="output" variability="discrete" description="Release command: false until the release sample, true from then on (rises exactly once)">
      <Boolean/>
    </ScalarVariable>
    <!-- 53 --><ScalarVariable name="qd1" valueReference="53" causality="output" variability="discrete" description="Reference angle of joint 1 at t_k">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 54 --><ScalarVariable name="qd2" valueReference="54" causality="output" variability="discrete" description="Reference angle of joint 2 at t_k">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 55 --><ScalarVariable name="qd1_dot" valueReference="55" causality="output" variability="discrete" description="Reference rate of joint 1 at t_k">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 56 --><ScalarVariable name="qd2_dot" valueReference="56" causality="output" variability="discrete" description="Reference rate of joint 2 at t_k">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 57 --><ScalarVariable name="qd1_ddot" valueReference="57" causality="output" variability="discrete" description="Reference acceleration of joint 1 at t_k">
      <Real unit="rad/s2"/>
    </ScalarVariable>
    <!-- 58 --><ScalarVariable name="qd2_ddot" valueReference="58" causality="output" variability="discrete" description="Reference acceleration of joint 2 at t_k">
      <Real unit="rad/s2"/>
    </ScalarVariable>
    <!-- 59 --><ScalarVariable name="e1" valueReference="59" causality="output" variability="discrete" description="Angle error e1 = qd1 - theta1_m">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 60 --><ScalarVariable name="e2" valueReference="60" causality="output" variability="discrete" description="Angle error e2 = qd2 - theta2_m">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 61 --><ScalarVariable name="e1_dot" valueReference="61" causality="output" variability="discrete" description="Rate error qd1_dot - omega1_m">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 62 --><ScalarVariable name="e2_dot" valueReference="62" causality="output" variability="discrete" description="Rate error qd2_dot - omega2_m">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 63 --><ScalarVariable name="tau_f1" valueReference="63" causality="output" variability="discrete" description="PD part tau_f1 = KD1 (e1_dot + Lambda1 e1) (Eq. 12)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 64 --><ScalarVariable name="tau_f2" valueReference="64" causality="output" variability="discrete" description="PD part tau_f2 = KD2 (e2_dot + Lambda2 e2) (Eq. 12)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 65 --><ScalarVariable name="phi1_M12" valueReference="65" causality="output" variability="discrete" description="Current estimate of M12 in phi1 (coupling inertia)">
      <Real unit="kg.m2"/>
    </ScalarVariable>
    <!-- 66 --><ScalarVariable name="phi1_M11" valueReference="66" causality="output" variability="discrete" description="Current estimate of M11 (joint 1 inertia)">
      <Real unit="kg.m2"/>
    </ScalarVariable>
    <!-- 67 --><ScalarVariable name="phi1_Mg1" valueReference="67" causality="output" variability="discrete" description="Current estimate of Mg1 (joint 1 gravity torque amplitude)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 68 --><ScalarVariable name="phi1_D1" valueReference="68" causality="output" variability="discrete" description="Current estimate of D1 (joint 1 viscous friction)">
      <Real unit="N.m.s/rad"/>
    </ScalarVariable>
    <!-- 69 --><ScalarVariable name="phi1_F1" valueReference="69" causality="output" variability="discrete" description="Current estimate of F1 (joint 1 Coulomb friction)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 70 --><ScalarVariable name="phi2_M12" valueReference="70" causality="output" variability="discrete" description="Current estimate of M12 in phi2 (coupling inertia)">
      <Real unit="kg.m2"/>
    </ScalarVariable>
    <!-- 71 --><ScalarVariable name="phi2_M22" valueReference="71" causality="output" variability="discrete" description="Current estimate of M22 (joint 2 inertia)">
      <Real unit="kg.m2"/>
    </ScalarVariable>
    <!-- 72 --><ScalarVariable name="phi2_Mg2" valueReference="72" causality="output" variability="discrete" description="Current estimate of Mg2 (joint 2 gravity torque amplitude)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 73 --><ScalarVariable name="phi2_D2" valueReference="73" causality="output" variability="discrete" description="Current estimate of D2 (joint 2 viscous friction, on theta2'-theta1')">
      <Real unit="N.m.s/rad"/>
    </ScalarVariable>
    <!-- 74 --><ScalarVariable name="phi2_F2" valueReference="74" causality="output" variability="discrete" description="Current estimate of F2 (joint 2 Coulomb friction, on theta2'-theta1')">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 75 --><ScalarVariable name="e_y_pred" valueReference="75" causality="output" variability="discrete" description="Predicted target error of the chosen release candidate (Eq. 21); frozen at release; 0 before the first prediction">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 76 --><ScalarVariable name="t_R" valueReference="76" causality="output" variability="discrete" description="Current release time (startTime + n Ts of the chosen candidate; the planned sample before the window)">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- 77 --><ScalarVariable name="stage" valueReference="77" causality="output" variability="discrete" description="Reference stage: 0 rest before any joint starts, 1 acceleration (until t_S1), 2 release stage (t_S1 .. t_S2), 3 deceleration (until the last joint stops), 4 hold">
      <Integer/>
    </ScalarVariable>
    <!-- 78 --><ScalarVariable name="saturated" valueReference="78" causality="output" variability="discrete" description="A torque was saturated at this sample">
      <Boolean/>
    </ScalarVariable>
    <!-- 79 --><ScalarVariable name="sat_count" valueReference="79" causality="output" variability="discrete" description="Number of samples with saturation since start of the throw">
      <Integer/>
    </ScalarVariable>
    <!-- 80 --><ScalarVariable name="estimating" valueReference="80" causality="output" variability="discrete" description="Estimates were updated at this sample (Eq. 14)">
      <Boolean/>
    </ScalarVariable>
    <!-- 81 --><ScalarVariable name="t_release" valueReference="81" causality="output" variability="discrete" description="Time of the release edge; -1 before">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- 82 --><ScalarVariable name="t_r_plan" valueReference="82" causality="calculatedParameter" variability="fixed" description="Planned release time t_r = t_t - t_f (relative to startTime)">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- 83 --><ScalarVariable name="t_f_plan" valueReference="83" causality="calculatedParameter" variability="fixed" description="Planned flight time t_f (Eq. 18)">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- 84 --><ScalarVariable name="theta1_r" valueReference="84" causality="calculatedParameter" variability="fixed" description="Release angle of joint 1 (inverse kinematics, theta1 &gt;= theta2)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 85 --><ScalarVariable name="theta2_r" valueReference="85" causality="calculatedParameter" variability="fixed" description="Release angle of joint 2">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 86 --><ScalarVariable name="omega1_r" valueReference="86" causality="calculatedParameter" variability="fixed" description="Release rate of joint 1 (Eq. 17 + inverse Jacobian)">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 87 --><ScalarVariable name="omega2_r" valueReference="87" causality="calculatedParameter" variability="fixed" description="Release rate of joint 2">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 88 --><ScalarVariable name="t_S1" valueReference="88" causality="calculatedParameter" variability="fixed" description="End of the acceleration stage (both joints)">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- 89 --><ScalarVariable name="t_S2" valueReference="89" causality="calculatedParameter" variability="fixed" description="End of the release stage t_r + t_c">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- 90 --><ScalarVariable name="t_start1" valueReference="90" causality="calculatedParameter" variability="fixed" description="Start of motion of joint 1">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- 91 --><ScalarVariable name="t_start2" valueReference="91" causality="calculatedParameter" variability="fixed" description="Start of motion of joint 2">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- 92 --><ScalarVariable name="k_r_plan" valueReference="92" causality="calculatedParameter" variability="fixed" description="Planned release sample round(t_r_plan / Ts)">
      <Integer/>
    </ScalarVariable>
    <!-- 93 --><ScalarVariable name="n_solutions" valueReference="93" causality="calculatedParameter" variability="fixed" description="Number of valid solutions t_f of Eq. 18 (the one with smallest max joint speed is used)">
      <Integer/>
    </ScalarVariable>
    <!-- 94 --><ScalarVariable name="tau_plan_max1" valueReference="94" causality="calculatedParameter" variability="fixed" description="Max |tau1| of the planned trajectory with the initial estimates (Eq. 3)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 95 --><ScalarVariable name="tau_plan_max2" valueReference="95" causality="calculatedParameter" variability="fixed" description="Max |tau2| of the planned trajectory with the initial estimates (Eq. 3)">
      <Real unit="N.m"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="51"/>
      <Unknown index="52"/>
      <Unknown index="53"/>
      <Unknown index="54"/>
      <Unknown index="55"/>
      <Unknown index="56"/>
      <Unknown index="57"/>
      <Unknown index="58"/>
      <Unknown index="59"/>
      <Unknown index="60"/>
      <Unknown index="61"/>
      <Unknown index="62"/>
      <Unknown index="63"/>
      <Unknown index="64"/>
      <Unknown index="65"/>
      <Unknown index="66"/>
      <Unknown index="67"/>
      <Unknown index="68"/>
      <Unknown index="69"/>
      <Unknown index="70"/>
      <Unknown index="71"/>
      <Unknown index="72"/>
      <Unknown index="73"/>
      <Unknown index="74"/>
      <Unknown index="75"/>
      <Unknown index="76"/>
      <Unknown index="77"/>
      <Unknown index="78"/>
      <Unknown index="79"/>
      <Unknown index="80"/>
      <Unknown index="81"/>
      <Unknown index="82"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="51"/>
      <Unknown index="52"/>
      <Unknown index="53"/>
      <Unknown index="54"/>
      <Unknown index="55"/>
      <Unknown index="56"/>
      <Unknown index="57"/>
      <Unknown index="58"/>
      <Unknown index="59"/>
      <Unknown index="60"/>
      <Unknown index="61"/>
      <Unknown index="62"/>
      <Unknown index="63"/>
      <Unknown index="64"/>
      <Unknown index="65"/>
      <Unknown index="66"/>
      <Unknown index="67"/>
      <Unknown index="68"/>
      <Unknown index="69"/>
      <Unknown index="70"/>
      <Unknown index="71"/>
      <Unknown index="72"/>
      <Unknown index="73"/>
      <Unknown index="74"/>
      <Unknown index="75"/>
      <Unknown index="76"/>
      <Unknown index="77"/>
      <Unknown index="78"/>
      <Unknown index="79"/>
      <Unknown index="80"/>
      <Unknown index="81"/>
      <Unknown index="82"/>
      <Unknown index="83"/>
      <Unknown index="84"/>
      <Unknown index="85"/>
      <Unknown index="86"/>
      <Unknown index="87"/>
      <Unknown index="88"/>
      <Unknown index="89"/>
      <Unknown index="90"/>
      <Unknown index="91"/>
      <Unknown index="92"/>
      <Unknown index="93"/>
      <Unknown index="94"/>
      <Unknown index="95"/>
      <Unknown index="96"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
