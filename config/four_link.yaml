# the four-link arm of issue 12 (config/arms/four_link.yaml) under the paper case's sea,
# tracked by the n-link adaptive-robust law (uw_arm_controller/nlink.py) on the default
# gains: none is given (K, K_D, damping_rate, gamma_*, eps), so the controller derives them from the arm,
# the step and the robust bound (nlink.default_gains; docs/tuning.md).
/**:
  ros__parameters:
    use_sim_time: true
    arm_description: four_link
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
    mode: adaptive_robust               # or adaptive, baseline (a^ held at the dry model), true_model (at the arm's actual parameters)
    fluid_speed_bound: 1.2796589651589803  # V_f = |u_c| + the waves' speed at the arm's reach
