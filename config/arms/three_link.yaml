# A three-link arm in 3-D, after small ROV arms such as the Reach Alpha: a yaw joint
# about the vertical, then two pitch joints. Base 2 m under the surface, where the
# waves are stronger. Strip theory: drag and added mass along each link by 5-point
# Gauss quadrature, so the plant asks the ocean for 15 points per step.
name: three_link
base: [0.0, 0.0, -2.0]
gravity: [0.0, 0.0, -9.8]
fluid_density: 1025.0
hydro_model: strip
strip_points: 5
links:
- name: turret
  length: 0.15
  radius: 0.04
  mass: 1.5
  centroid: [0.075, 0.0, 0.0]
  inertia: [0.0012, 0.0034, 0.0034]
  axis: [0.0, 0.0, 1.0]
  added_mass: [0.0, 0.77, 0.77]
  added_inertia: [0.0, 0.0, 0.0]
  volume: 0.000754
  drag: 4.9
  coulomb: 0.2
  viscous: 0.1
- name: upper
  length: 0.35
  radius: 0.035
  mass: 2.0
  centroid: [0.175, 0.0, 0.0]
  inertia: [0.0012, 0.0211, 0.0211]
  origin: [0.15, 0.0, 0.0]
  axis: [0.0, -1.0, 0.0]
  added_mass: [0.0, 1.38, 1.38]
  added_inertia: [0.0, 0.0, 0.0]
  volume: 0.001347
  drag: 12.6
  coulomb: 0.2
  viscous: 0.1
- name: fore
  length: 0.3
  radius: 0.03
  mass: 1.2
  centroid: [0.15, 0.0, 0.0]
  inertia: [0.0005, 0.0093, 0.0093]
  origin: [0.35, 0.0, 0.0]
  axis: [0.0, -1.0, 0.0]
  added_mass: [0.0, 0.87, 0.87]
  added_inertia: [0.0, 0.0, 0.0]
  volume: 0.000848
  drag: 9.2
  coulomb: 0.1
  viscous: 0.05
