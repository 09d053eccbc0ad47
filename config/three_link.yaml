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
    mode: adaptive_robust
