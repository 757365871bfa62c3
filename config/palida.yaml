# SPDX-License-Identifier: Apache-2.0
# pkmd configuration: a PaLiDA-like 6-UPS hexapod with linear direct drives.
# Installed as /etc/pkmd/pkmd.yaml; another file is chosen with `pkmd --config PATH`.
#
# Units are SI throughout (m, kg, kg m^2, s, N, A, rad). Frames and symbols are those of
# docs/model.md: base frame z up; platform frame at the TCP, in the platform joint plane;
# strut j = 0..5 runs from base joint a_j to platform joint p_j.
#
# Every key below is required and checked at load: a wrong unit or range, a misspelt or
# unknown key, or a home pose the machine cannot reach stops the daemon with the file,
# line and key at fault. A reload with a bad file changes nothing.

machine:
  geometry:
    # a_j: centres of the base (cardan) joints [m], base frame. [x, y, z] per strut.
    base_joints:
      - [0.5909, -0.1042, 0.0]     # strut 0
      - [0.5909, 0.1042, 0.0]      # strut 1
      - [-0.2052, 0.5638, 0.0]     # strut 2
      - [-0.3857, 0.4596, 0.0]     # strut 3
      - [-0.3857, -0.4596, 0.0]    # strut 4
      - [-0.2052, -0.5638, 0.0]    # strut 5
    # p_j: centres of the platform (spherical) joints [m], platform frame.
    platform_joints:
      - [0.1414, -0.1414, 0.0]     # strut 0
      - [0.1414, 0.1414, 0.0]      # strut 1
      - [0.0518, 0.1932, 0.0]      # strut 2
      - [-0.1932, 0.0518, 0.0]     # strut 3
      - [-0.1932, -0.0518, 0.0]    # strut 4
      - [0.0518, -0.1932, 0.0]     # strut 5
    # n_j: first axis of each cardan joint, fixed in the base [unit vector, no unit], base
    # frame. Normalised on load; refused if |n| is off 1 by more than 1e-3.
    ujoint_first_axes:
      - [0.082476662, -0.996592996, 0.0]    # strut 0
      - [-0.082476662, -0.996592996, 0.0]   # strut 1
      - [0.821744923, 0.569855492, 0.0]     # strut 2
      - [0.904310476, 0.426875347, 0.0]     # strut 3
      - [-0.904310476, 0.426875347, 0.0]    # strut 4
      - [-0.821744923, 0.569855492, 0.0]    # strut 5
    # Pose the machine starts from and parks at: [x, y, z] of the TCP [m], base frame, and
    # roll-pitch-yaw [alpha, beta, gamma] [rad], R = Rz(gamma) Ry(beta) Rx(alpha).
    # Checked at load: every strut inside strut_length_limits, no cardan joint singular,
    # J_q within limits.min_jacobian_rcond.
    home_pose: [0.0, 0.0, 0.8, 0.0, 0.0, 0.0]
    # [min, max] strut length q_j = |a_j -> platform joint| [m]; 0 < min < max.
    strut_length_limits: [0.70, 1.15]

  # Gravitational acceleration [m/s^2], base frame. |g| < 100.
  gravity: [0.0, 0.0, -9.81]

  # Rigid bodies: mass [kg] > 0; inertia = principal moments about the body's own centre
  # of gravity [kg m^2], each > 0 and each at most the sum of the other two.
  bodies:
    platform:
      mass: 12.0                   # [kg], with everything mounted on it
      com: [0.0, 0.0, 0.04]        # centre of gravity [m], platform frame, from the TCP
      inertia: [0.20, 0.20, 0.36]  # [kg m^2] about x, y, z of the platform frame
      # Optional: products of inertia [Ixy, Ixz, Iyz] about the COM, platform frame [kg m^2],
      # tensor elements (Ixy = -sum m x y); zero when the platform axes are principal. With
      # them the full tensor must be positive definite, its principal moments a rigid body's.
      inertia_products: [0.0, 0.0, 0.0]
    ring:                          # cardan cross, one per strut; its centre of gravity is a_j
      mass: 1.0                    # [kg]
      inertia: [0.002, 0.003, 0.003]  # [kg m^2] about (n, s, n x s); only the first matters
    stator:                        # drive housing, turns with the strut, one per strut
      mass: 6.0                    # [kg]
      com_from_base_joint: 0.22    # [m] from a_j along the strut, in [0, max strut length]
      inertia: [0.10, 0.10, 0.008]  # [kg m^2] about (s x u, s, u); u along the strut
    slider:                        # moving rod of the linear drive, one per strut
      mass: 2.5                    # [kg]
      com_from_platform_joint: 0.35  # [m] back from the platform joint, in [0, max strut length]
      inertia: [0.05, 0.05, 0.002]  # [kg m^2] about (s x u, s, u)

  # Linear direct drives, the same six.
  drives:
    force_constant: 100.0          # k_F [N/A] > 0: strut force per motor current
    current_limit: 25.0            # peak motor current [A] > 0
    encoder_resolution: 1.0e-6     # absolute linear scale [m/count], in (0, 0.001]
    friction:                      # the plant's truth; the controller's estimate may differ
      coulomb: 15.0                # [N] >= 0
      viscous: 40.0                # [N s/m] >= 0

  # Workspace limits enforced by kinematics, dimensionless, each in (0, 1).
  limits:
    # Smallest sigma = |u_j x n_j| (sine of the angle strut-to-cardan-axis) accepted:
    # below it the cardan joint is singular and the pose is refused.
    min_cardan_sigma: 0.05
    # Smallest reciprocal condition estimate of the actuator Jacobian, rcond(J_q) ~ 1/cond,
    # accepted: nearer singular the platform could move with the drives held. This machine
    # has cond(J_q) 10-13 on the benchmark circle: 1e-3 leaves a wide margin.
    min_jacobian_rcond: 1.0e-3

control:
  rate_hz: 2000                    # cycle rate [Hz], in [100, 10000]: 2000 is a 500 us period

# The per-cycle controller (paper Fig. 1). Gains are acceleration-level: a correction in
# m/s^2 per metre of error, made a force by an inertia: the constant nominal_inertia in
# modes pid and feedforward, the pose-dependent M_q in mode decoupled. Reloadable
# (SIGHUP / pkmctl reload); new gains take effect at standstill only.
controller:
  mode: decoupled                  # pid | feedforward | decoupled
  # The one tuning rule of all modes: crossover and phase margin of the loop of one drive
  # (a double integrator behind command_delay periods of delay, the velocity estimate as
  # computed) at the least favourable pose. The kp/ki/kd below are what `pkm-sim --design`
  # computes from these figures. 60 Hz: kp is within 3 % of the largest any crossover gives
  # at 2 kHz (65 Hz), with a 12 dB gain margin (docs/tracking.md).
  design:
    bandwidth_hz: 60.0             # [Hz], below rate/4
    phase_margin_deg: 50.0         # [deg]
    # Crossover / integral corner per mode [-], 0 (no integral) or >= 1: the corner a factor
    # 6 below the lowest crossover the mode's loop has. Decoupled crosses over at 60 Hz at
    # every pose (corner 10 Hz); under the constant m_nom the heaviest coupled mode (62 kg)
    # crosses over at 9.2 Hz (corner 1.5 Hz). The model modes integrate while moving only.
    integral_ratio:
      pid: 40.0
      feedforward: 40.0
      decoupled: 6.0
  # From the encoder sample to the middle of the period its current acts [periods]: the
  # synchronous drives apply a command at the next SYNC (1) and hold it for a period (0.5).
  # The delay the design and the stability checks assume: the machine's, not a tuning knob.
  command_delay: 1.5               # [periods] in [0, 10]
  # How far the computed force is extrapolated, to the instant its current acts [periods]:
  # command_delay normally; 0 computes it for the sample's instant (1.5 periods late).
  feedforward_lead: 1.5            # [periods] in [0, 10]
  # The PD modes' error rate: matched (the desired positions through the same difference and
  # filter as the encoders', so that their lags cancel) or measured (q_d' - filtered q', the
  # paper's; mode pid always).
  velocity_estimate: matched       # matched | measured
  # m_nom: the smallest modal inertia (eigenvalue of M_q) along the benchmark motion,
  # 5.07 kg. A larger m_nom would give the lightest coupled mode more loop gain than the
  # design: with the smallest diagonal (M_q)_jj, 18.3 kg, it would cross over at 131 Hz with
  # 22 deg of phase margin and 3 dB of gain margin.
  nominal_inertia: 5.0             # [kg] > 0
  velocity_filter_hz: 500.0        # first-order filter on the encoder difference [Hz]
  # Anti-windup: the integral's acceleration |ki int e| per drive is at most this; no drive
  # integrates while its current is clipped. Mode pid's integral carries the weight.
  integral_acceleration_limit: 60.0  # [m/s^2]; pid's reaches 48 on the benchmark
  gains:
    pid:         {kp: 38470.4, ki: 362575.1, kd: 353.652}  # [1/s^2, 1/s^3, 1/s]
    feedforward: {kp: 38470.4, ki: 362575.1, kd: 353.652}  # [1/s^2, 1/s^3, 1/s]
    decoupled:   {kp: 37703.3, ki: 2368966.4, kd: 368.020} # [1/s^2, 1/s^3, 1/s]
  # The controller's friction estimate, added to the computed force in the model modes.
  # One number for every drive, or a list of six (pkm-identify estimate writes six, identified on
  # the machine, into identified.yaml: pkmd --overlay; docs/identification.md).
  friction_estimate:
    coulomb: 15.0                  # [N] >= 0
    viscous: 40.0                  # [N s/m] >= 0
    ramp_velocity: 0.0002          # below this desired speed the Coulomb term is ramped [m/s] > 0
  # Crossing one is a fault: the drives are disabled and the fault latches (never a clamp).
  limits:
    following_error: 0.005         # max |q_d - q| per drive [m]; pid peaks at 2.7 mm on the benchmark
    strut_velocity: 1.5            # max measured strut speed [m/s]
    stroke_margin: 0.0             # tolerance beyond strut_length_limits [m]
    encoder_jump: 0.002            # max change of one encoder in one cycle [m] (4 m/s at 2 kHz)

# The simulated plant (pkm-sim, pkm-plant, the loopback default): the truth differs from the
# controller's model by these errors, so feedforward is never perfect.
plant:
  payload:                         # merged into the platform body
    mass: 2.0                      # [kg] >= 0
    com: [0.03, 0.0, 0.04]         # [m], platform frame, from the TCP
    inertia: [0.004, 0.004, 0.004] # [kg m^2] about its own COM, platform frame
  mass_error:                      # relative errors of the bodies' masses [-], > -1
    platform: 0.02
    ring: 0.04
    stator: -0.03
    slider: 0.05
  friction_scale:                  # truth / machine.drives.friction per drive [-] >= 0
    coulomb: [1.00, 1.10, 0.90, 1.05, 0.95, 1.15]
    viscous: [1.00, 0.90, 1.10, 1.05, 0.85, 0.95]
  # Optional: current_noise, white noise on each drive's current, standard deviation as a share of
  # the peak [-] in [0, 0.1] (0 here; scripts/identify uses 0.001), and noise_seed (default 1).
  substeps: 4                      # RK4 steps per control period (8 kHz at 2 kHz)

# The benchmark motion of the paper (section 4): a circle about home in a plane inclined
# about the base x-axis, accelerated from standstill with bounded jerk.
motion:
  benchmark:
    diameter: 0.30                 # [m]
    incline_deg: 45.0              # plane rotated about base x [deg]
    speed: 1.0                     # path speed held for the full-speed turns [m/s]
    acceleration: 10.0             # tangential [m/s^2]
    jerk: 200.0                    # tangential [m/s^3]
    full_speed_turns: 1.0          # turns at full speed [-] >= 1

# Fault thresholds of the running machine (all optional; these are the defaults). Crossing
# one is a fault with a defined stop (docs/faults.md).
supervision:
  max_missing_tpdos: 3        # position TPDOs extrapolated in a row; one more is a fault [1]
  enable_timeout: 2.0         # from enable to every drive in operation enabled [s]; at least twice the
                              # CiA 402 walk: 2 x 4 statusword changes x (TPDO inhibit + 2 cycles), 0.088 s here
  stop_time: 0.25             # controlled stop: the path's speed ramped to zero [s]
  max_saturation_time: 0.05   # current saturated without a break [s]
  max_overruns_in_a_row: 10   # RT cycles overrun or missed in a row (5 ms; drives' watchdog 10) [1]
  stroke_guard: 0.005         # a controlled stop begun now must end this far from the stroke ends [m]
  sdo_timeout: 0.2            # one SDO exchange while bringing the drives up [s]
  receive_deadline: 300.0e-6  # TPDOs collected until this long after SYNC; later ones count late [s]

# CANopen buses (CiA 402 drives). The default: three 1 Mbit/s buses of two drives each, a
# 4-byte position TPDO per drive, one RPDO per bus carrying both drives' currents (dummy
# mapping), statusword event-driven with a 10 ms inhibit time: 347.5 bit times per 500 us =
# 69.5 %. Drive j is node j+1 on bus j/2 (the default drive layout); `pkmd --check` lists what
# start-up writes to each drive. `loopback:NAME` is the in-process bus with the emulated
# drives and plant (no hardware, no kernel CAN); `socketcan:can0` a real interface or vcan.
can:
  buses:
    - {name: can0, spec: "loopback:can0", bitrate: 1.0e6, load_limit: 0.70}
    - {name: can1, spec: "loopback:can1", bitrate: 1.0e6, load_limit: 0.70}
    - {name: can2, spec: "loopback:can2", bitrate: 1.0e6, load_limit: 0.70}
  # The drives take the CiA 402 target torque 0x6071 in per mille of their rated current
  # (0x6075, written: 2.5 A, so 2.5 mA steps; 8 A's 8 mA steps made feedforward's standstill
  # creep by 5 um in 200 ms), limited to the peak current by 0x6073/0x6072 (written from
  # machine.drives.current_limit: 10000 per mille); position 0x6064 in encoder
  # counts (these drives have no factor group; a drive with one gets 0x6091/0x6092 = 1 in its
  # commissioning: list). Their EDS is family B of config/eds/, compiled in ("builtin:"); a
  # real drive names its own file (eds: relative to this file's directory, or absolute).
  drives:
    - {node_id: 1, bus: can0, eds: builtin:pkmd-emulated-drive-b.eds, current_unit: per_mille, rated_current: 2.5, identity: {product_code: 0x403}}
    - {node_id: 2, bus: can0, eds: builtin:pkmd-emulated-drive-b.eds, current_unit: per_mille, rated_current: 2.5, identity: {product_code: 0x403}}
    - {node_id: 3, bus: can1, eds: builtin:pkmd-emulated-drive-b.eds, current_unit: per_mille, rated_current: 2.5, identity: {product_code: 0x403}}
    - {node_id: 4, bus: can1, eds: builtin:pkmd-emulated-drive-b.eds, current_unit: per_mille, rated_current: 2.5, identity: {product_code: 0x403}}
    - {node_id: 5, bus: can2, eds: builtin:pkmd-emulated-drive-b.eds, current_unit: per_mille, rated_current: 2.5, identity: {product_code: 0x403}}
    - {node_id: 6, bus: can2, eds: builtin:pkmd-emulated-drive-b.eds, current_unit: per_mille, rated_current: 2.5, identity: {product_code: 0x403}}

