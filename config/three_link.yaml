# The three_link arm (config/arms/three_link.yaml) under the paper case's sea, tracked by the n-link
# adaptive-robust law (uw_arm_controller/nlink.py).
/**:
  ros__parameters:
    use_sim_time: true
    arm_description: three_link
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
    # A light arm: lower gains (K_D dt / H must stay well under 1 at dt = 1 ms), and a
    # wider boundary layer, since its drag bound rho is some 8 N m near the surface.
    K: [10.0, 10.0, 10.0]        # 1/s
    K_D: [30.0, 20.0, 10.0]      # N m s/rad
    gamma_inertial: 0.2
    gamma_drag: 20.0
    gamma_friction: 1.0
    eps: 0.2                     # rad/s
    fluid_speed_bound: 1.1082824955033628  # V_f = |u_c| + the waves' speed at the arm's reach
    amplitude: [0.7853981633974483, 0.5235987755982988, 0.7853981633974483]  # pi/4, pi/6, pi/4
    omega: 3.141592653589793
