# A typical four-Mecanum-wheel kit robot with 100 mm wheels: aluminium plate chassis,
# four geared 16 mm DC motors with encoders, battery at the rear (so G sits 10 mm behind
# the centre of the wheel rectangle).
name: kit-100mm
description: >
  100 mm Mecanum-wheel kit robot: 220 mm wheelbase, 240 mm track, 3.4 kg, Maxon DC-Max 16 S
  motors through a 19:1 planetary gearhead, 6 V drive limit.
geometry:
  l1: {value: 120, unit: mm, source: "estimate: 220 mm wheelbase, G 10 mm behind its middle (battery at the rear)"}
  l2: {value: 100, unit: mm, source: "estimate: 220 mm wheelbase, G 10 mm behind its middle (battery at the rear)"}
  d1: {value: 120, unit: mm, source: "estimate: 240 mm track (wheel centre to wheel centre), G on the centre line"}
  d2: {value: 120, unit: mm, source: "estimate: 240 mm track (wheel centre to wheel centre), G on the centre line"}
  wheel_radius: {value: 50, unit: mm, source: "100 mm Mecanum wheel (diameter over the rollers)"}
  delta_1: {value: 45, unit: deg, source: "standard Mecanum wheel, X pattern seen from above, numbering of thesis Fig. 2.3"}
  delta_2: {value: -45, unit: deg, source: "standard Mecanum wheel, X pattern seen from above, numbering of thesis Fig. 2.3"}
  delta_3: {value: -45, unit: deg, source: "standard Mecanum wheel, X pattern seen from above, numbering of thesis Fig. 2.3"}
  delta_4: {value: 45, unit: deg, source: "standard Mecanum wheel, X pattern seen from above, numbering of thesis Fig. 2.3"}
inertia:
  m_G: {value: 2.4, unit: kg, source: "estimate: chassis plates 0.9 kg, four motors with gearheads and encoders 0.4 kg, 2S 5 Ah battery 0.5 kg, electronics and fasteners 0.6 kg"}
  m_w: {value: 0.25, unit: kg, source: "estimate: 100 mm Mecanum wheel with aluminium hub and nine rubber rollers, typically 0.2-0.3 kg"}
  J_Gzz: {value: 0.02768, unit: kg m^2, source: "estimate: uniform plate 300 mm x 220 mm, m_G (0.30^2 + 0.22^2) / 12 = 2.4 x 0.1384 / 12"}
  J_w22: {value: 1.896e-4, unit: kg m^2, source: "estimate: solid cylinder R = 50 mm, width h = 40 mm, about a diameter: m_w (3 R^2 + h^2) / 12 = 0.25 x 0.0091 / 12"}
  J_w33: {value: 3.125e-4, unit: kg m^2, source: "estimate: solid cylinder about its axis, m_w R^2 / 2 = 0.25 x 0.05^2 / 2"}
drive:
  motor: maxon-dcmax16s
  gear_ratio: {value: 19, unit: "1", source: "estimate: 16 mm planetary gearhead, 19:1 reduction (no-load wheel speed 43 rad/s, 2.2 m/s)"}
  supply_voltage_limit: {value: 6, unit: V, source: "estimate: the motor's nominal voltage U_n; the H-bridge limits its output to it"}
  encoder_counts_per_rev: {value: 38912, unit: count, source: "estimate: 512-line quadrature encoder on the motor (2048 counts per motor turn) times the 19:1 gear"}
  control_rate: {value: 1000, unit: Hz, source: "estimate: the product's default control rate"}
