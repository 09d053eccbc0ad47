# The paper's two-link arm as an arm description (config/arms/paper.yaml: the plant of
# MODEL.md 4 through the n-link dynamics) under the paper case's sea, tracked by the
# n-link adaptive-robust law (uw_arm_controller/nlink.py) along the paper's trajectory.
# (config/paper_case.yaml is the paper case itself: the paper plant and the paper law.)
/**:
  ros__parameters:
    use_sim_time: true
    arm_description: paper       # config/arms/paper.yaml
ocean:
  ros__parameters:
    current: [0.5, 0.0, 0.0]
    wave_amplitude: 0.5
    wave_length: 10.0
    depth: 5.0
    wave_heading: 0.0
    g: 9.8
    dispersion: paper
plant:
  ros__parameters:
    dt: 0.001
    steps: 3000
controller:
  ros__parameters:
    dt: 0.001
    mode: adaptive_robust        # or baseline (estimates held at the dry model, no robust term), adaptive, true_model
    K: [10.0, 10.0]
    K_D: [50.0, 50.0]
    gamma_inertial: 0.5
    gamma_drag: 50.0
    gamma_friction: 1.0
    eps: 0.01
    # V_f (m/s): the arm stays in the plane z = -5 (vertical joint axes), so the
    # paper's bound at the base, |u_c| + u_wa, is exact (MODEL.md 5).
    fluid_speed_bound: 0.6074331714702816
    amplitude: [0.5235987755982988, 0.7853981633974483]  # pi/6, pi/4 (MODEL.md 5)
    omega: 3.141592653589793
