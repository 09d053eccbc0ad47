# The four-link arm of issue 12, as a new user wrote it from the README: a yaw turret, then
# three pitch joints (shoulder, elbow, a light wrist), 1.5 / 2.5 / 1.2 / 0.5 kg, 2 m down.
# With the n-link law's old fixed defaults (K_D 50 N m s/rad on every joint, eps 0.01 rad/s)
# its wrist diverged within 400 steps; config/four_link.yaml runs it on the derived
# default gains (docs/tuning.md).
name: four_link
base: [0.0, 0.0, -2.0]
hydro_model: lumped
links:
- name: turret
  length: 0.1
  radius: 0.05
  mass: 1.5
  centroid: [0.05, 0.0, 0.0]
  inertia: [0.0019, 0.0022, 0.0022]
  axis: [0.0, 0.0, 1.0]
  added_mass: [0.0, 0.8, 0.8]
  volume: 0.00079
  drag: 5.1
  coulomb: 0.2
  viscous: 0.1
- name: shoulder
  length: 0.4
  radius: 0.04
  mass: 2.5
  centroid: [0.2, 0.0, 0.0]
  inertia: [0.002, 0.0343, 0.0343]
  origin: [0.1, 0.0, 0.0]
  axis: [0.0, -1.0, 0.0]
  added_mass: [0.0, 2.06, 2.06]
  volume: 0.002
  drag: 19.7
  coulomb: 0.2
  viscous: 0.1
- name: elbow
  length: 0.35
  radius: 0.03
  mass: 1.2
  centroid: [0.175, 0.0, 0.0]
  inertia: [0.00054, 0.0125, 0.0125]
  origin: [0.4, 0.0, 0.0]
  axis: [0.0, -1.0, 0.0]
  added_mass: [0.0, 1.01, 1.01]
  volume: 0.00099
  drag: 12.9
  coulomb: 0.1
  viscous: 0.05
- name: wrist
  length: 0.1
  radius: 0.03
  mass: 0.5
  centroid: [0.05, 0.0, 0.0]
  inertia: [0.00023, 0.00053, 0.00053]
  origin: [0.35, 0.0, 0.0]
  axis: [0.0, -1.0, 0.0]
  added_mass: [0.0, 0.29, 0.29]
  volume: 0.00028
  drag: 3.7
  coulomb: 0.05
  viscous: 0.02
