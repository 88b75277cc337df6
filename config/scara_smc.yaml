# scara_smc: the experiment of Erbatur, Sabanovic and Kaynak (1996), "Robot Trajectory
# Control in Cartesian Space with Sliding Modes", Section IV.
#
# Written by `python -m scara_smc.tools.parameter_file` from parameter_definitions.yaml
# beside this file, which gives each parameter's default, type, unit, allowed range, meaning
# and the paper's equation or table: change the defaults there. This file is those defaults
# in ROS parameter-file form, to copy and change: `--ros-args --params-file FILE`. Values
# under /** are read by every node that declares them (the others ignore them); the node
# sections hold only what differs between nodes. A node's own section beats `-p` on the
# command line when it comes first (rclcpp#953), so everything a user may want to change
# with `-p` is under /**.
/**:
  ros__parameters:
    joint_names: [base_joint, elbow_joint]
    period: 0.001                       # s
    time_mode: lock_step                # lock_step | real_time
    command_interface: joint_state      # joint_state | float64_multi_array
    frame_id: base_link
    marker_period_samples: 40
    required_subscriber: ''
    graph_nodes:
      plant: plant
      trajectory: trajectory
      controller: controller
    graph_check_period: 0.1             # s
    diagnostics_period: 1.0             # s
    evaluation_period_samples:
      lock_step: 1                      # samples
      real_time: 10                     # samples
    arm:
      p1: 3.1877                        # kg m^2
      p2: 0.1168                        # kg m^2
      p3: 0.163                         # kg m^2
      link1_length: 0.359               # m
      link2_length: 0.24                # m
    path:
      start: [-0.3, 0.3]                # m
      end: [0.3, 0.4]                   # m
      ramp_up_duration: 0.5             # s
      cruise_duration: 1.0              # s
      ramp_down_duration: 0.5           # s
      hold_duration: 0.5                # s
      workspace_margin: 0.02            # m
    coulomb_friction: [3.0, 1.67]       # N m
    torque_limits: [245.0, 39.2]        # N m
    encoder_counts_per_revolution: 153600
    integration_substeps: 4
    initial_pose: from_path             # from_path | joint_positions
    elbow_sign: 1                       # -1 | 1
    initial_joint_positions: [0.0, 1.5707963267948966]  # rad
    tip_disturbance_force: [0.0, 0.0]   # N
    tip_disturbance_profile: constant   # constant | step | sinusoid
    tip_disturbance_start: 0.0          # s
    tip_disturbance_frequency: 0.0      # Hz
    payload_mass: 0.0                   # kg
    friction_scale: 1.0
    measurement_delay_samples: 0
    autostart: true
    after_run: idle                     # idle | hold | exit
    hold_publish_period: 0.1            # s
    start_settle_time: 0.5              # s
    lock_step_timeout: 5.0              # s
    command_timeout_periods: 5
    start_lead_periods: 300
    catch_up_share: 0.1
    state_timeout_periods: 5
    loop_criteria:
      min_in_time_share: 0.95
      max_missed_periods: 0
      max_torque_off_periods: 0
      max_tracking_error: 0.02          # m
    late_period_tolerance: 0.5
    scheduling:
      policy: auto                      # auto | other | fifo | rr
      priority: 80
      cpus: auto
      lock_memory: auto                 # auto | locked | unlocked
      cpu_idle: auto                    # auto | poll | default
      cpu_time_limit: 0.0               # s
      threads: process                  # loop | process
      runaway_budget: 0.9               # CPUs
      runaway_window: 0.2               # s
      runaway_starvation: 0.25          # s
      runaway_startup_window: 10.0      # s
      required: false
    deadline_spin_margin: 0.00015       # s
    clock_period_samples: 1             # samples
    setpoint_batch_samples: 5           # samples
    setpoint_phase: 0.5                 # periods
    lookahead_samples: 50
    control_law: chattering_free_smc    # boundary_layer_smc | cartesian_pd | chattering_free_smc | computed_torque | sign_smc
    nominal_configuration: [0.0, 1.5707963267948966]  # rad
    boundary_layer_smc:
      sliding_slope: [100.0, 80.0]      # 1/s
      switching_gain: [40.0, 40.0]      # N
      boundary_layer: [0.05, 0.05]      # m/s
      force_limit: [150.0, 150.0]       # N
    cartesian_pd:
      stiffness: [5000.0, 20000.0]      # N/m
      damping: [150.0, 600.0]           # N s/m
      force_limit: [150.0, 150.0]       # N
    chattering_free_smc:
      sliding_slope: [100.0, 80.0]      # 1/s
      lyapunov_rate: [1.5, 15.0]        # 1/s
      update_gain: [0.05, 0.065]
      force_limit: [150.0, 150.0]       # N
    computed_torque:
      stiffness: [900.0, 900.0]         # 1/s^2
      damping: [60.0, 60.0]             # 1/s
      model_inertia_scale: 1.0
      force_limit: [150.0, 150.0]       # N
    sign_smc:
      sliding_slope: [100.0, 80.0]      # 1/s
      switching_gain: [40.0, 40.0]      # N
      force_limit: [150.0, 150.0]       # N

controller:
  ros__parameters:
    scheduling:
      priority: 75

recorder:
  ros__parameters:
    scheduling:
      priority: 10
      cpus: ''
      lock_memory: unlocked             # auto | locked | unlocked
      cpu_idle: default                 # auto | poll | default
      runaway_budget: 1.5               # CPUs

trajectory:
  ros__parameters:
    scheduling:
      priority: 70
