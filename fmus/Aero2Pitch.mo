within ;
model Aero2Pitch
  "Quanser Aero 2, 1-DoF pitch (yaw locked): two DC motors with propellers, voltage u on rotor 0 and -u on rotor 1"
  // Same equations, names and defaults as twin/plant.py (see shared/plant.md).
  parameter Real J_p(unit = "kg.m2") = 0.0232 "pitch moment of inertia";
  parameter Real D_p(unit = "N.m.s/rad") = 0.00104 "pitch viscous damping";
  parameter Real K_sp(unit = "N.m/rad") = 0.0204 "gravity (restoring) stiffness";
  parameter Real D_t(unit = "m") = 0.168 "thrust arm: pivot to rotor axis";
  parameter Real R_m(unit = "Ohm") = 8.4 "armature resistance";
  parameter Real k_t(unit = "N.m/A") = 0.042 "motor torque constant";
  parameter Real k_m(unit = "V.s/rad") = 0.042 "motor back-EMF constant";
  parameter Real J_r(unit = "kg.m2") = 4.4e-5 "rotor + propeller + hub inertia";
  parameter Real k_d(unit = "N.m.s/rad") = 8e-5 "rotor viscous drag";
  parameter Real k_f(unit = "N.s2/rad2") = 2.1e-6 "propeller thrust coefficient";
  parameter Real i_max(unit = "A") = 2.0 "amplifier current limit";
  parameter Real u_max(unit = "V") = 24.0 "amplifier voltage limit";
  parameter Real theta0(unit = "rad") = 0.0 "initial pitch angle";
  parameter Real omega0(unit = "rad/s") = 0.0 "initial pitch rate";

  input Real u(unit = "V") "motor voltage command (rotor 0: +u, rotor 1: -u)";
  output Real theta(unit = "rad", start = theta0, fixed = true) "pitch angle, positive = front rotor up";
  output Real omega(unit = "rad/s", start = omega0, fixed = true) "pitch rate";
  output Real power(unit = "W") "electrical power drawn by both motors";
  output Real i0(unit = "A") "armature current of rotor 0";
  output Real i1(unit = "A") "armature current of rotor 1";
  output Real energy(unit = "J", start = 0.0, fixed = true) "electrical energy drawn by both motors since initialization";
  Real w0(unit = "rad/s", start = 0.0, fixed = true) "speed of rotor 0";
  Real w1(unit = "rad/s", start = 0.0, fixed = true) "speed of rotor 1";
  Real u0(unit = "V") "voltage on rotor 0, clipped";
  Real u1(unit = "V") "voltage on rotor 1, clipped";
  Real F0(unit = "N") "thrust of rotor 0";
  Real F1(unit = "N") "thrust of rotor 1";
equation
  u0 = min(max(u, -u_max), u_max);
  u1 = -u0;
  i0 = min(max((u0 - k_m * w0) / R_m, -i_max), i_max);
  i1 = min(max((u1 - k_m * w1) / R_m, -i_max), i_max);
  J_r * der(w0) = k_t * i0 - k_d * w0;
  J_r * der(w1) = k_t * i1 - k_d * w1;
  F0 = k_f * w0 * abs(w0);
  F1 = k_f * w1 * abs(w1);
  der(theta) = omega;
  J_p * der(omega) = D_t * (F0 - F1) - D_p * omega - K_sp * sin(theta);
  power = abs(u0 * i0) + abs(u1 * i1);
  der(energy) = power;
  annotation(experiment(StartTime = 0, StopTime = 80, Interval = 0.1));
end Aero2Pitch;
