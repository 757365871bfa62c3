machine:
  geometry:
    base_joints:
      - [0.5909, -0.1042, 0.0]
      - [0.5909, 0.1042, 0.0]
      - [-0.2052, 0.5638, 0.0]
      - [-0.3857, 0.4596, 0.0]
      - [-0.3857, -0.4596, 0.0]
      - [-0.2052, -0.5638, 0.0]
    platform_joints:
      - [0.1414, -0.1414, 0.0]
      - [0.1414, 0.1414, 0.0]
      - [0.0518, 0.1932, 0.0]
      - [-0.1932, 0.0518, 0.0]
      - [-0.1932, -0.0518, 0.0]
      - [0.0518, -0.1932, 0.0]
    ujoint_first_axes:
      - [0.082476662, -0.996592996, 0.0]
      - [-0.082476662, -0.996592996, 0.0]
      - [0.821744923, 0.569855492, 0.0]
      - [0.904310476, 0.426875347, 0.0]
      - [-0.904310476, 0.426875347, 0.0]
      - [-0.821744923, 0.569855492, 0.0]
    home_pose: [0.0, 0.0, 0.8, 0.0, 0.0, 0.0]
    strut_length_limits: [0.70, 1.15]
  gravity: [0.0, 0.0, -9.81]
  bodies:
    platform:
      mass: 12.0
      com: [0.0, 0.0, 0.04]
      inertia: [0.20, 0.20, 0.36]
    ring:
      mass: 1.0
      inertia: [0.002, 0.003, 0.003]
    stator:
      mass: 6.0
      com_from_base_joint: 0.22
      inertia: [0.10, 0.10, 0.008]
    slider:
      mass: 2.5
      com_from_platform_joint: 0.35
      inertia: [0.05, 0.05, 0.002]
  drives:
    force_constant: 100.0
    current_limit: 25.0
    encoder_resolution: 1.0e-6
    friction:
      coulomb: 15.0
      viscous: 40.0
  limits:
    min_cardan_sigma: 0.05
    min_jacobian_rcond: 1.0e-3
control:
  rate_hz: 2000
controller:
  mode: decoupled
  design:
    bandwidth_hz: 40.0
    phase_margin_deg: 50.0
    integral_ratio: {pid: 40.0, feedforward: 40.0, decoupled: 6.0}
  nominal_inertia: 5.0
  command_delay: 1.5
  feedforward_lead: 1.5
  velocity_estimate: matched
  velocity_filter_hz: 500.0
  integral_acceleration_limit: 60.0
  gains:
    pid:         {kp: 22814.0, ki: 143344.5, kd: 224.649}
    feedforward: {kp: 22895.9, kd: 222.349}
    decoupled:   {kp: 22895.9, kd: 222.349}
  friction_estimate:
    coulomb: 15.0
    viscous: 40.0
    ramp_velocity: 0.002
  limits:
    following_error: 0.005
    strut_velocity: 1.5
    stroke_margin: 0.0
    encoder_jump: 0.002
plant:
  payload:
    mass: 2.0
    com: [0.03, 0.0, 0.04]
    inertia: [0.004, 0.004, 0.004]
  mass_error:
    platform: 0.02
    ring: 0.04
    stator: -0.03
    slider: 0.05
  friction_scale:
    coulomb: [1.00, 1.10, 0.90, 1.05, 0.95, 1.15]
    viscous: [1.00, 0.90, 1.10, 1.05, 0.85, 0.95]
  substeps: 4
motion:
  benchmark:
    diameter: 0.30
    incline_deg: 45.0
    speed: 1.0
    acceleration: 10.0
    jerk: 200.0
    full_speed_turns: 1.0
