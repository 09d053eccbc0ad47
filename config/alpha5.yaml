# a Reach Alpha 5-style arm from its URDF (config/arms/alpha5.urdf, hydrodynamics in config/arms/alpha5.yaml) under the paper case's sea,
# tracked by the n-link adaptive-robust law (uw_arm_controller/nlink.py) on the default
# gains: none is given (K, K_D, damping_rate, gamma_*, eps), so the controller derives them from the arm,
# the step and the robust bound (nlink.default_gains; docs/tuning.md).
/**:
  ros__parameters:
    use_sim_time: true
    arm_description: alpha5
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
    # qd = q0 + A (1 - cos(omega t)): the bends' swing within their URDF velocity limit
    # (0.5 rad/s: |A| omega = 0.471), the rolls' (no limit) as the other arms'
    amplitude: [0.5, 0.15, 0.15, 0.5]
    fluid_speed_bound: 1.0261999222730944  # V_f = |u_c| + the waves' speed at the arm's reach
