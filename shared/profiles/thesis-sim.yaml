# The robot the thesis simulates in chapter 2 (sections 2.2 to 2.5).
name: thesis-sim
description: >
  Simulation robot of thesis chapter 2: 200 mm x 100 mm wheel rectangle centred on G,
  R = 10 mm, X-pattern rollers; all masses and inertias 1 in SI units as in section 2.4.
geometry:
  l1: {value: 100, unit: mm, source: "thesis section 2.2 (simulation parameters)"}
  l2: {value: 100, unit: mm, source: "thesis section 2.2 (simulation parameters)"}
  d1: {value: 50, unit: mm, source: "thesis section 2.2 (simulation parameters)"}
  d2: {value: 50, unit: mm, source: "thesis section 2.2 (simulation parameters)"}
  wheel_radius: {value: 10, unit: mm, source: "thesis section 2.2 (simulation parameters)"}
  delta_1: {value: 45, unit: deg, source: "thesis section 2.2 (delta_1 = delta_4 = 45 deg)"}
  delta_2: {value: -45, unit: deg, source: "thesis section 2.2 (delta_2 = delta_3 = -45 deg)"}
  delta_3: {value: -45, unit: deg, source: "thesis section 2.2 (delta_2 = delta_3 = -45 deg)"}
  delta_4: {value: 45, unit: deg, source: "thesis section 2.2 (delta_1 = delta_4 = 45 deg)"}
inertia:
  m_G: {value: 1, unit: kg, source: "thesis section 2.4: all inertial parameters taken as the unit"}
  m_w: {value: 1, unit: kg, source: "thesis section 2.4: all inertial parameters taken as the unit"}
  J_Gzz: {value: 1, unit: kg m^2, source: "thesis section 2.4: all inertial parameters taken as the unit"}
  J_w22: {value: 1, unit: kg m^2, source: "thesis section 2.4: all inertial parameters taken as the unit"}
  J_w33: {value: 1, unit: kg m^2, source: "thesis section 2.4: all inertial parameters taken as the unit"}
drive:
  motor: maxon-dcmax16s
  gear_ratio: {value: 1, unit: "1", source: "thesis section 2.5: the motor law is applied at the wheel with no gearbox"}
  supply_voltage_limit: {value: 6, unit: V, source: "estimate: the motor's nominal voltage U_n (thesis section 2.5); the thesis gives no supply"}
  encoder_counts_per_rev: {value: 2048, unit: count, source: "estimate: not in the thesis; a 512-line quadrature encoder on the wheel shaft (4 x 512)"}
  control_rate: {value: 1000, unit: Hz, source: "estimate: not in the thesis; the product's default control rate"}
