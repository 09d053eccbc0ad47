# A two-link arm in a vertical plane: the joint axes are horizontal (-y), so gravity and
# buoyancy act (eq. 4) and the waves' vertical velocity reaches the links. Base 3 m
# under the surface in 5 m of water. Cylinders of aluminium-like density; added mass
# C_A rho pi r^2 L (C_A = 1) across each link and m_a L^2 / 12 about its centroid;
# drag 1/2 rho C_d (2 r) L with C_d = 1; joint friction (8) from the seals.
name: vertical_two_link
base: [0.0, 0.0, -3.0]
gravity: [0.0, 0.0, -9.8]
fluid_density: 1025.0
hydro_model: lumped
links:
- name: upper
  length: 0.5
  radius: 0.05
  mass: 8.0
  centroid: [0.25, 0.0, 0.0]
  inertia: [0.01, 0.172, 0.172]
  axis: [0.0, -1.0, 0.0]      # +q lifts the link: +x turns towards +z
  added_mass: [0.0, 4.02, 4.02]
  added_inertia: [0.0, 0.084, 0.084]
  volume: 0.003927            # pi r^2 L
  drag: 25.6
  coulomb: 0.5
  viscous: 0.3
- name: fore
  length: 0.4
  radius: 0.03
  mass: 5.0
  centroid: [0.2, 0.0, 0.0]
  inertia: [0.0023, 0.067, 0.067]
  origin: [0.5, 0.0, 0.0]
  axis: [0.0, -1.0, 0.0]
  added_mass: [0.0, 1.16, 1.16]
  added_inertia: [0.0, 0.0155, 0.0155]
  volume: 0.001131
  drag: 12.3
  coulomb: 0.3
  viscous: 0.2
