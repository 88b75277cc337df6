# scara_smc: the experiment of Erbatur, Sabanovic and Kaynak (1996), "Robot Trajectory
# Control in Cartesian Space with Sliding Modes", Section IV.
#
# A ROS 2 parameter file: `--ros-args --params-file config/scara_smc.yaml`. Values under /**
# are read by every node that declares them (the others ignore them); the node sections at the
# end hold only what differs between nodes.
# Types, units and allowed ranges of every entry: parameter_definitions.yaml beside this file.
/**:
  ros__parameters:
    joint_names: [base_joint, elbow_joint]
    period: 0.001                       # T, s: the DSP's servo period
    time_mode: lock_step                # lock_step (simulated /clock) | real_time (wall clock)
    command_interface: joint_state      # joint_state | float64_multi_array (ros2_control)
    frame_id: base_link
    diagnostics_period: 1.0             # s of wall time between /diagnostics
    graph_nodes:                        # the only publishers each node acts on
      plant: plant                      # (relative to the node's namespace, or absolute)
      trajectory: trajectory
      controller: controller
    graph_check_period: 0.1             # s between looks for other publishers on the inputs
    required_subscriber: ''             # node that must be subscribed before sample 0
    evaluation_period_samples:          # true state, F, sigma, e on every n-th sample
      lock_step: 1                      # the complete bag
      real_time: 10                     # a publication costs as much as the law's period
    clock_period_samples: 1             # lock_step: /clock on every n-th sample
    marker_period_samples: 40           # ~/markers on every n-th sample (25 Hz); 0: none
    arm:                                # the arm as known to the controller and the plant
      p1: 3.1877                        # kg m^2, eq. (38)
      p2: 0.1168                        # kg m^2
      p3: 0.1630                        # kg m^2
      link1_length: 0.359               # L1, m (not legible in the paper; see MODEL)
      link2_length: 0.24                # L2, m
    path:                               # Figs. 4-5: straight line, "1 - cos" speed ramps
      start: [-0.30, 0.30]              # m, base_link frame
      end: [0.30, 0.40]                 # m
      ramp_up_duration: 0.5             # s
      cruise_duration: 1.0              # s
      ramp_down_duration: 0.5           # s
      hold_duration: 0.5                # s; the experiment lasts the sum: 2.5 s
      workspace_margin: 0.02            # m kept from the singular boundary of the workspace
    # plant
    coulomb_friction: [3.0, 1.67]       # f1, f2, N m (Table 1, best reading)
    torque_limits: [245.0, 39.2]        # amplifier saturation, N m (Table 1)
    encoder_counts_per_revolution: 153600
    integration_substeps: 4             # RK4 sub-steps per period
    initial_pose: from_path             # from_path (IK of path.start) | joint_positions
    elbow_sign: 1                       # IK branch: +1 for q2 > 0, -1 for q2 < 0
    initial_joint_positions: [0.0, 1.5707963267948966]  # rad, used with joint_positions
    # plant-side scenarios (the controller is not told)
    tip_disturbance_force: [0.0, 0.0]   # N, external force on the tip, base_link frame
    tip_disturbance_profile: constant   # constant | step | sinusoid
    tip_disturbance_start: 0.0          # s
    tip_disturbance_frequency: 0.0      # Hz (sinusoid)
    payload_mass: 0.0                   # kg at the tip
    friction_scale: 1.0                 # x coulomb_friction
    measurement_delay_samples: 0        # joint states this many samples late
    autostart: true                     # start once connected (false: wait for ~/start)
    after_run: idle                     # idle | hold (final state every hold_publish_period) | exit
    hold_publish_period: 0.1            # s
    start_settle_time: 0.5              # s after the graph is connected
    lock_step_timeout: 5.0              # s of wall time for a command before aborting
    late_period_tolerance: 0.5          # real_time: late if woken > 0.5 T after a deadline
    command_timeout_periods: 5          # real_time: safe torque off after 5 periods silent
    loop_criteria:                      # a run that misses one of these failed (exit 1)
      min_in_time_share: 0.95           # real_time: commands before the next deadline
      max_missed_periods: 0             # real_time
      max_torque_off_periods: 0         # real_time
      max_tracking_error: 0.02          # m, largest |x_d - x| (the paper's law: about 5 mm)
    deadline_spin_margin: 0.00015       # real_time: s polled before each deadline
    scheduling:                         # real_time: SCHED_FIFO; the plant's values (the loop's
      policy: auto                      # top priority); controller and trajectory go below it
      priority: 80
      cpus: auto
      lock_memory: auto
      cpu_idle: auto
      cpu_time_limit: 0.0               # s without blocking before SIGXCPU; 0: no limit
      threads: process                  # process (DDS threads too) | loop (the loop's thread)
      runaway_budget: 0.9               # CPUs the real-time threads may use together ...
      runaway_window: 0.2               # ... over this many s, or the watchdog demotes them
      runaway_startup_window: 10.0      # s: the window until the loop runs (start-up is busy)
      runaway_starvation: 0.25          # s a normal process may wait for a CPU, at most
      required: false
    # trajectory
    lookahead_samples: 50               # setpoints published ahead of the clock
    setpoint_batch_samples: 5           # real_time: setpoints go out every 5 periods
    setpoint_phase: 0.5                 # real_time: half a period after the plant's deadline
    # controller
    state_timeout_periods: 5            # real_time: input stale after 5 periods silent
    control_law: chattering_free_smc
    nominal_configuration: [0.0, 1.5707963267948966]  # rad: Mn = diag of Lambda here (eq. 57)
    chattering_free_smc:                # eq. (60)
      sliding_slope: [100.0, 80.0]      # c11, c22, 1/s
      lyapunov_rate: [1.5, 15.0]        # d11, d22, 1/s
      update_gain: [0.050, 0.065]       # k11, k22
      force_limit: [150.0, 150.0]       # N, bound of sat[.] on Fx, Fy
    sign_smc:                           # conventional SMC on the same surface (chatters)
      sliding_slope: [100.0, 80.0]      # 1/s
      switching_gain: [40.0, 40.0]      # eta, N
      force_limit: [150.0, 150.0]       # N
    boundary_layer_smc:                 # the same with sat(sigma / phi)
      sliding_slope: [100.0, 80.0]      # 1/s
      switching_gain: [40.0, 40.0]      # eta, N
      boundary_layer: [0.05, 0.05]      # phi, m/s
      force_limit: [150.0, 150.0]       # N
    cartesian_pd:
      stiffness: [5000.0, 20000.0]      # Kp, N/m
      damping: [150.0, 600.0]           # Kd, N s/m
      force_limit: [150.0, 150.0]       # N
    computed_torque:                    # operational-space, with its own model of the arm
      stiffness: [900.0, 900.0]         # Kp, 1/s^2 (30 rad/s)
      damping: [60.0, 60.0]             # Kd, 1/s
      model_inertia_scale: 1.0          # 1 = the nominal arm's p1, p2, p3
      force_limit: [150.0, 150.0]       # N

# Node sections only for what differs between nodes. A node's own section beats `-p` on the
# command line (rclcpp#953), so everything a user may want to change with `-p` is above.
trajectory:
  ros__parameters:
    scheduling:
      priority: 70                      # below the plant and the controller

controller:
  ros__parameters:
    scheduling:
      priority: 75                      # below the plant, above the trajectory

recorder:                               # the bag recorder of experiment and of recorder
  ros__parameters:
    scheduling:                         # below the loop, above normal processes
      priority: 10
      cpus: ''
      lock_memory: unlocked
      cpu_idle: default
      runaway_budget: 1.5               # it takes every message of every topic
