# The paper's two-link arm (MODEL.md 1, 2, 4) as a description: vertical joint axes,
# base on the seabed; link 2's added mass and drag scale with cos q2 (scale_joint: 2).
name: paper
base: [0.0, 0.0, -5.0]
base_rpy: [0.0, 0.0, 0.0]
gravity: [0.0, 0.0, -9.8]
fluid_density: 1025.0
hydro_model: lumped
strip_points: 5
coulomb_velocity: 0.05
links:
- name: link1
  length: 0.5
  radius: 0.05
  mass: 8.0
  centroid: [0.25, 0.0, 0.0]
  inertia: [0.0, 0.172, 0.172]
  origin: [0.0, 0.0, 0.0]
  rpy: [0.0, 0.0, 0.0]
  axis: [0.0, 0.0, 1.0]
  added_mass: [2.0, 2.0, 2.0]
  added_inertia: [0.1, 0.1, 0.1]
  volume: 0.003926990816987242
  buoyancy_centre: null
  drag: 1.17
  drag_point: null
  coulomb: 0.0
  viscous: 0.0
  scale_joint: 0
- name: link2
  length: 0.4
  radius: 0.03
  mass: 5.0
  centroid: [0.2, 0.0, 0.0]
  inertia: [0.0, 0.067, 0.067]
  origin: [0.5, 0.0, 0.0]
  rpy: [0.0, 0.0, 0.0]
  axis: [0.0, 0.0, 1.0]
  added_mass: [1.5, 1.5, 1.5]
  added_inertia: [0.04, 0.04, 0.04]
  volume: 0.0011309733552923255
  buoyancy_centre: null
  drag: 0.34
  drag_point: null
  coulomb: 0.0
  viscous: 0.0
  scale_joint: 2
