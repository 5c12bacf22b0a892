# Maxon DC-Max 16 S brushed DC motor, the example motor of thesis section 2.5.
# The motor law at the wheel, M = C_u U - C_v phi_dot, is built from these four values
# (host/src/mecanum/model/motor.py): C_u = N M_stall / U_n, C_v = N^2 (M_stall - M_n) / omega_n.
name: maxon-dcmax16s
description: Maxon DC-Max 16 S, 6 V winding, as quoted in thesis section 2.5
nominal_voltage: {value: 6, unit: V, source: "thesis section 2.5 (U_n), quoting the Maxon DC-Max 16 S datasheet"}
nominal_torque: {value: 4.04, unit: mN m, source: "thesis section 2.5 (M_n), quoting the Maxon DC-Max 16 S datasheet"}
nominal_speed: {value: 506.8, unit: rad/s, source: "thesis section 2.5 (omega_n), quoting the Maxon DC-Max 16 S datasheet"}
stall_torque: {value: 10.5, unit: mN m, source: "thesis section 2.5 (starting torque M_1), quoting the Maxon DC-Max 16 S datasheet"}
