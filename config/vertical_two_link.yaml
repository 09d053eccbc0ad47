# The vertical_two_link arm (config/arms/vertical_two_link.yaml) under the paper case's sea, tracked by the n-link
# adaptive-robust law (uw_arm_controller/nlink.py).
/**:
  ros__parameters:
    use_sim_time: true
    arm_description: vertical_two_link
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
    K: [10.0, 10.0]              # 1/s
    K_D: [50.0, 50.0]            # N m s/rad
    gamma_inertial: 0.5          # adaptation gain of each base inertial parameter
    gamma_drag: 50.0             # of each drag coefficient
    gamma_friction: 1.0          # of each friction coefficient
    eps: 0.01                    # rad/s, the robust term's boundary layer
    fluid_speed_bound: 0.8619368629507983  # V_f = |u_c| + the waves' speed at the arm's reach
    amplitude: [0.5235987755982988, 0.7853981633974483]   # qd = A (1 - cos(omega t)): pi/6, pi/4
    omega: 3.141592653589793
