# The paper case (config/paper_case.yaml) in a time-varying current: a first-order
# Gauss-Markov process about the paper's u_c = (0.5, 0, 0) m/s (time constant 10 s,
# 0.1 m/s per axis, speed clipped at 1.0 m/s, seed 7); waves, arm and gains as in the paper.
# A ROS 2 parameters file: `--ros-args --params-file config/gauss_markov_current.yaml`.
/**:
  ros__parameters:
    use_sim_time: true           # every node follows the plant's /clock
ocean:
  ros__parameters:
    current: [0.5, 0.0, 0.0]     # u_c, m/s
    wave_amplitude: 0.5          # xi_a, m
    wave_length: 10.0            # L_w, m
    depth: 5.0                   # h, m
    wave_heading: 0.0            # rad, waves travel along +x
    g: 9.8                       # m/s^2
    dispersion: paper            # shallow/deep rule: v_w = 3.949 m/s
    current_time_constant: 10.0  # tau_c, s (0 = steady)
    current_sigma: 0.1           # stationary std dev per axis, m/s (0 = steady)
    current_max_speed: 1.0       # speed clip, m/s (0 = none; needed when sigma > 0)
    current_seed: 7              # the noise's seed: the same seed, the same current
plant:
  ros__parameters:
    dt: 0.001                    # s
    steps: 3000                  # N: t = 0..3 s
    m1: 8.0
    m2: 5.0
    I1: 0.172
    I2: 0.067
    r1: 0.05
    r2: 0.03
    L1: 0.5
    L2: 0.4
    Lc1: 0.25
    Lc2: 0.2
    base: [0.0, 0.0, -5.0]
    m_ad1: 2.0
    m_ad2: 1.5                   # times cos q2
    I_ad1: 0.1
    I_ad2: 0.04                  # times cos q2
    b1: 1.17
    b2: 0.34                     # times |cos q2|
    configuration_dependent: true
controller:
  ros__parameters:
    dt: 0.001
    mode: adaptive_robust        # or baseline (a^ held at a^(0), no robust term)
    K: [10.0, 10.0]
    K_D: [50.0, 50.0]
    Gamma: [0.9, 0.2, 0.07, 120.0, 0.5]
    eps: 0.01
    # a_hat0 defaults to the dry nominal model of the paper's arm (unchanged here).
    # fluid_speed_bound V_f: with the Gauss-Markov current the clip replaces |u_c|, a
    # true bound on the current's speed: V_f = 1.0 + u_wa at the base (z = -5 m),
    # u_wa = 0.10743 m/s as in the paper case, so V_f = 1.10743 m/s
    # (uw_ocean_env.ocean.fluid_speed_bound, full precision).
    fluid_speed_bound: 1.1074331714702816
    L1: 0.5
    Lc1: 0.25
    Lc2: 0.2
