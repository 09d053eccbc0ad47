# The paper case (config/paper_case.yaml) without waves: wave_amplitude 0, the
# paper's current u_c = 0.5 m/s along +x alone; arm and gains as in the paper.
# A ROS 2 parameters file: `--ros-args --params-file config/paper_case.yaml`.
/**:
  ros__parameters:
    use_sim_time: true           # every node follows the plant's /clock
ocean:
  ros__parameters:
    current: [0.5, 0.0, 0.0]     # u_c, m/s
    wave_amplitude: 0.0          # xi_a, m: no waves
    wave_length: 10.0            # L_w, m
    depth: 5.0                   # h, m
    wave_heading: 0.0            # rad, waves travel along +x
    g: 9.8                       # m/s^2
    dispersion: paper            # shallow/deep rule: v_w = 3.949 m/s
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
    # fluid_speed_bound V_f = |u_c| + u_wa with no waves (xi_a = 0, so u_wa = 0):
    # V_f = |(0.5, 0, 0)| + 0 = 0.5 m/s.
    fluid_speed_bound: 0.5
    L1: 0.5
    Lc1: 0.25
    Lc2: 0.2
