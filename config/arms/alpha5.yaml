# The alpha5 arm: its URDF (alpha5.urdf: the chain, the inertials, joint friction) and what a
# URDF does not hold, keyed by URDF link name (docs/arm_files.md, "From URDF"). Base 2 m
# down, the arm reaching along +x. Per link, cylinders of radius 0.02 m in sea water:
# added mass rho pi r^2 L across the link, volume pi r^2 L, drag b = rho C_d r L with
# C_d = 1.2 (b = 1/2 rho C_d (2 r) L).
urdf: alpha5.urdf
name: alpha5
base: [0.0, 0.0, -2.0]
hydro_model: strip
strip_points: 3
links:
  m3_inline_link:
    length: 0.15
    radius: 0.02
    added_mass: [0.0, 0.193, 0.193]
    volume: 0.000188
    drag: 3.69
  m2_upper_link:
    length: 0.145
    radius: 0.02
    added_mass: [0.0, 0.187, 0.187]
    volume: 0.000182
    drag: 3.57
  m2_fore_link:
    length: 0.16
    radius: 0.02
    added_mass: [0.0, 0.206, 0.206]
    volume: 0.000201
    drag: 3.94
  m1_wrist_link:
    length: 0.09              # wrist and jaws, to the tool frame
    radius: 0.02
    added_mass: [0.0, 0.116, 0.116]
    volume: 0.000113
    drag: 2.21
