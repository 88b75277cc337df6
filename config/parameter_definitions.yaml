# Definitions of every scara_smc parameter, declared once, in generate_parameter_library's
# terms: type (double, int, bool, string, double_array, int_array, string_array),
# default_value, description, read_only (false: may be set while the node runs) and validation
# with that library's validators (gt<>, gt_eq<>, lt_eq<>, bounds<>, fixed_size<>,
# element_bounds<>, lower_element_bounds<>, upper_element_bounds<>, one_of<>) plus one of this
# package, scara_smc::element_gt (every element > its argument). Nested keys are the dotted
# names. Four keys are this package's own: nodes (which nodes declare the parameter; graph:
# every node of the graph, scara_smc/registry.py, a registered one too),
# node_defaults (the default of the nodes it names, instead of default_value), unit, and
# run_control (true: how the run is driven, watched and scheduled on its host, not what the
# experiment is; experiment --external compares a node started elsewhere on every other one).
# The gains of each control law (<law>.*) are declared by the law itself, on its Gains
# fields (scara_smc/core/laws/gains.py), in the same terms, and added to these; the sections
# at the end give the package's laws their values (a law of another package gives its own).
# config/scara_smc.yaml is these defaults as a ROS parameter file, written from this file by
# `python -m scara_smc.tools.parameter_file`. Rules that tie several parameters together are
# small functions in scara_smc/params/rules.py. Each node builds its ROS ParameterDescriptors,
# its defaults and its checks from this file, and so do the ROS-free tools.
joint_names:
  type: string_array
  default_value: [base_joint, elbow_joint]
  nodes: [plant, controller]
  read_only: true
  validation:
    fixed_size<>: [2]
  description: Names of the base and elbow joints, in that order.
period:
  type: double
  default_value: 0.001                  # T, s: the DSP's servo period
  nodes: [graph]
  unit: s
  read_only: true
  validation:
    gt<>: [0.0]
    lt_eq<>: [0.1]
  description: Servo sample period T.
time_mode:
  type: string
  default_value: lock_step              # lock_step (simulated /clock) | real_time (wall clock)
  nodes: [graph, recorder]
  read_only: true
  validation:
    one_of<>: [[lock_step, real_time]]
  description: >-
    lock_step: the plant publishes simulated time on /clock and advances a period only when the
    command answering the last state has arrived. real_time: wall-clock periods.
command_interface:
  type: string
  default_value: joint_state            # joint_state | float64_multi_array (ros2_control)
  nodes: [plant, controller]
  read_only: true
  validation:
    one_of<>: [[joint_state, float64_multi_array]]
  description: >-
    joint_state: sensor_msgs/JointState with names and effort on joint_commands, stamped with
    the state it answers. float64_multi_array: std_msgs/Float64MultiArray on
    effort_controller/commands in joint_names order, as a ros2_control
    JointGroupEffortController takes it.
frame_id:
  type: string
  default_value: base_link
  nodes: [graph]
  read_only: true
  description: >-
    Frame of the setpoints, of the task-space force and of the markers: the arm's base, the root
    link of the plant's robot_description.
marker_period_samples:
  type: int
  default_value: 40                     # ~/markers on every n-th sample (25 Hz); 0: none
  nodes: [plant, trajectory]
  read_only: true
  validation:
    bounds<>: [0, 100000]
  description: >-
    Markers for viewers (visualization_msgs/MarkerArray on ~/markers, in frame_id) on every n-th
    sample: the plant draws the arm at its encoder angles, the trajectory the desired point (and
    the whole path once at the start); 0 for none. Not on the 1 ms loop's deadline: the plant
    builds them after the joint state is out.
required_subscriber:
  type: string
  default_value: ''                     # node that must be subscribed before sample 0
  nodes: [graph]
  run_control: true
  read_only: false
  description: >-
    Fully qualified name of a node (a recorder) that must have subscribed to every per-period
    topic a node publishes before that node sends its first sample; empty for none. The
    experiment tool sets it to its own recorder so that the bag misses no first sample; with the
    standalone recorder, give /scara_smc_recorder. The plant's first sample also waits until
    that recorder says on <name>/progress that its readers count the plant's writers (one that
    publishes no progress, such as ros2 bag, is given start_settle_time instead), and in
    lock-step the plant waits while the recorder reports there that it has fallen behind. May
    be set until the node sends its first sample (experiment sets it on nodes started
    elsewhere).

graph_nodes:
  plant:
    type: string
    default_value: plant                # (relative to the node's namespace, or absolute)
    nodes: [graph]
    read_only: true
    description: >-
      The plant's node name, relative to each node's namespace or absolute: the only node whose
      joint states and /clock the others act on. Any other publisher there is an intruder: the
      nodes go safe, say so on /diagnostics, and experiment fails the run.
  trajectory:
    type: string
    default_value: trajectory
    nodes: [graph]
    read_only: true
    description: The trajectory generator's node name, the only publisher of setpoints.
  controller:
    type: string
    default_value: controller
    nodes: [graph]
    read_only: true
    description: The controller's node name, the only publisher of commands.
graph_check_period:
  type: double
  default_value: 0.1                    # s between looks for other publishers on the inputs
  nodes: [graph]
  run_control: true
  unit: s
  read_only: true
  validation:
    gt_eq<>: [0.01]
    lt_eq<>: [10.0]
  description: >-
    Wall-clock interval at which each node looks for unexpected publishers on its inputs.
    At least 10 ms: a shorter one is a timer that keeps a (real-time) thread busy.
diagnostics_period:
  type: double
  default_value: 1.0                    # s of wall time between /diagnostics
  nodes: [graph]
  run_control: true
  unit: s
  read_only: true
  validation:
    gt_eq<>: [0.01]
    lt_eq<>: [3600.0]
  description: >-
    Wall-clock interval between loop statistics on /diagnostics. At least 10 ms: a shorter
    one is a timer that keeps a (real-time) thread busy.
evaluation_period_samples:
  lock_step:
    type: int
    default_value: 1                    # the complete bag
    nodes: [plant, controller]
    unit: samples
    read_only: true
    validation:
      bounds<>: [1, 1000]
    description: >-
      lock_step: plant/true_joint_states and the controller's force, sliding_surface and
      tracking_error are published on every n-th sample (1 = every sample, the complete bag).
      The loop itself (joint_states, setpoints, commands) is never thinned; report then takes
      the tip from the encoders and F from the commands (tau = J^T F), and a period costs four
      publications fewer.
  real_time:
    type: int
    default_value: 10                   # a publication costs as much as the law's period
    nodes: [plant, controller]
    unit: samples
    read_only: true
    validation:
      bounds<>: [1, 1000]
    description: >-
      real_time: the same on every n-th sample. Each of these publications costs its writer
      about 15-30 us of CPU and the recorder about 25 us to take (bench/publish_cost.py,
      bench/recorder.py): with four per period, about a sixth of the whole graph's CPU per
      period, so the default keeps them off nine periods in ten.

arm:
  p1:
    type: double
    default_value: 3.1877               # kg m^2, eq. (38)
    nodes: [plant, controller]
    unit: kg m^2
    read_only: true
    validation:
      gt<>: [0.0]
      lt_eq<>: [1000.0]
    description: Inertia parameter p1 of M(q), eq. (38).
  p2:
    type: double
    default_value: 0.1168               # kg m^2
    nodes: [plant, controller]
    unit: kg m^2
    read_only: true
    validation:
      gt<>: [0.0]
      lt_eq<>: [1000.0]
    description: Inertia parameter p2 of M(q), eq. (38).
  p3:
    type: double
    default_value: 0.163                # kg m^2
    nodes: [plant, controller]
    unit: kg m^2
    read_only: true
    validation:
      bounds<>: [0.0, 1000.0]
    description: Inertia parameter p3 of M(q), eq. (38).
  link1_length:
    type: double
    default_value: 0.359                # L1, m (not legible in the paper; see MODEL)
    nodes: [graph]
    unit: m
    read_only: true
    validation:
      gt<>: [0.0]
      lt_eq<>: [10.0]
    description: Length L1 of link 1 (base to elbow).
  link2_length:
    type: double
    default_value: 0.24                 # L2, m
    nodes: [graph]
    unit: m
    read_only: true
    validation:
      gt<>: [0.0]
      lt_eq<>: [10.0]
    description: Length L2 of link 2 (elbow to tip).

path:
  start:
    type: double_array
    default_value: [-0.3, 0.3]          # m, base_link frame
    nodes: [graph]
    unit: m
    read_only: true
    validation:
      fixed_size<>: [2]
      element_bounds<>: [-20.0, 20.0]
    description: Start point (x, y) of the straight-line path in base_link.
  end:
    type: double_array
    default_value: [0.3, 0.4]           # m
    nodes: [graph]
    unit: m
    read_only: true
    validation:
      fixed_size<>: [2]
      element_bounds<>: [-20.0, 20.0]
    description: End point (x, y) of the straight-line path in base_link.
  ramp_up_duration:
    type: double
    default_value: 0.5                  # s
    nodes: [graph]
    unit: s
    read_only: true
    validation:
      gt<>: [0.0]
      lt_eq<>: [3600.0]
    description: Duration of the 1 - cos acceleration ramp.
  cruise_duration:
    type: double
    default_value: 1.0                  # s
    nodes: [graph]
    unit: s
    read_only: true
    validation:
      bounds<>: [0.0, 3600.0]
    description: Duration of the constant-speed segment.
  ramp_down_duration:
    type: double
    default_value: 0.5                  # s
    nodes: [graph]
    unit: s
    read_only: true
    validation:
      gt<>: [0.0]
      lt_eq<>: [3600.0]
    description: Duration of the 1 - cos deceleration ramp.
  hold_duration:
    type: double
    default_value: 0.5                  # s; the experiment lasts the sum: 2.5 s
    nodes: [graph]
    unit: s
    read_only: true
    validation:
      bounds<>: [0.0, 86400.0]
    description: Time the tip holds the end point; the experiment lasts ramps + cruise + hold.
  workspace_margin:
    type: double
    default_value: 0.02                 # m kept from the singular boundary of the workspace
    nodes: [graph]
    unit: m
    read_only: true
    validation:
      bounds<>: [0.0, 1.0]
    description: >-
      Smallest distance the path may come to the boundary of the reachable annulus |L1 - L2| <=
      r <= L1 + L2, where the arm is singular.
coulomb_friction:
  type: double_array
  default_value: [3.0, 1.67]            # f1, f2, N m (Table 1, best reading)
  nodes: [plant]
  unit: N m
  read_only: true
  validation:
    fixed_size<>: [2]
    element_bounds<>: [0.0, 1000.0]
  description: Coulomb friction torques f1, f2 of the base and elbow joints.
torque_limits:
  type: double_array
  default_value: [245.0, 39.2]          # amplifier saturation, N m (Table 1)
  nodes: [plant]
  unit: N m
  read_only: true
  validation:
    fixed_size<>: [2]
    "scara_smc::element_gt": [0.0]
    upper_element_bounds<>: [10000.0]
  description: Amplifier saturation of the base and elbow torques.
encoder_counts_per_revolution:
  type: int
  default_value: 153600
  nodes: [plant]
  read_only: true
  validation:
    bounds<>: [1, 1000000000]
  description: Encoder counts per joint revolution; the position quantum is 2 pi / N rad.
integration_substeps:
  type: int
  default_value: 4                      # RK4 sub-steps per period
  nodes: [plant]
  read_only: true
  validation:
    bounds<>: [1, 1000]
  description: RK4 sub-steps per period (friction reversals are resolved to one sub-step).
initial_pose:
  type: string
  default_value: from_path              # from_path (IK of path.start) | joint_positions
  nodes: [plant]
  read_only: true
  validation:
    one_of<>: [[from_path, joint_positions]]
  description: >-
    from_path: start at rest with the tip on path.start (inverse kinematics, branch elbow_sign).
    joint_positions: start at rest at initial_joint_positions.
elbow_sign:
  type: int
  default_value: 1                      # IK branch: +1 for q2 > 0, -1 for q2 < 0
  nodes: [plant]
  read_only: true
  validation:
    one_of<>: [[-1, 1]]
  description: Inverse-kinematics branch, the sign of q2.
initial_joint_positions:
  type: double_array
  default_value: [0.0, 1.5707963267948966]  # rad, used with joint_positions
  nodes: [plant]
  unit: rad
  read_only: true
  validation:
    fixed_size<>: [2]
    element_bounds<>: [-6.283185307179586, 6.283185307179586]
  description: Initial joint angles when initial_pose is joint_positions.
tip_disturbance_force:
  type: double_array
  default_value: [0.0, 0.0]             # N, external force on the tip, base_link frame
  nodes: [plant]
  unit: N
  read_only: true
  validation:
    fixed_size<>: [2]
    element_bounds<>: [-10000.0, 10000.0]
  description: >-
    Amplitude of the external force the environment applies to the tip (base_link frame); the
    controller is not told.
tip_disturbance_profile:
  type: string
  default_value: constant               # constant | step | sinusoid
  nodes: [plant]
  read_only: true
  validation:
    one_of<>: [[constant, step, sinusoid]]
  description: >-
    constant: always the amplitude; step: the amplitude from tip_disturbance_start on; sinusoid:
    amplitude x sin(2 pi f (t - tip_disturbance_start)) from then on.
tip_disturbance_start:
  type: double
  default_value: 0.0                    # s
  nodes: [plant]
  unit: s
  read_only: true
  validation:
    bounds<>: [0.0, 86400.0]
  description: Onset of a step or sinusoidal tip force.
tip_disturbance_frequency:
  type: double
  default_value: 0.0                    # Hz (sinusoid)
  nodes: [plant]
  unit: Hz
  read_only: true
  validation:
    bounds<>: [0.0, 500.0]
  description: Frequency f of a sinusoidal tip force.
payload_mass:
  type: double
  default_value: 0.0                    # kg at the tip
  nodes: [plant]
  unit: kg
  read_only: true
  validation:
    bounds<>: [0.0, 1000.0]
  description: >-
    Point mass carried at the tip (adds m (L1^2 + L2^2), m L2^2, m L1 L2 to p1, p2, p3); the
    controller keeps its nominal model.
friction_scale:
  type: double
  default_value: 1.0                    # x coulomb_friction
  nodes: [plant]
  read_only: true
  validation:
    bounds<>: [0.0, 100.0]
  description: The plant's Coulomb friction is coulomb_friction times this.
measurement_delay_samples:
  type: int
  default_value: 0                      # joint states this many samples late
  nodes: [plant]
  read_only: true
  validation:
    bounds<>: [0, 1000]
  description: >-
    Joint states report the encoders as they read this many samples earlier (sensor and
    transport delay).
autostart:
  type: bool
  default_value: true                   # configure and activate by itself (false: wait unconfigured)
  nodes: [graph]
  run_control: true
  read_only: false
  description: >-
    Drive the lifecycle by itself, as a lifecycle manager would: configure at start, then
    activate (the plant once the controller and the trajectory are connected). When false, the
    node waits unconfigured for a manager (ros2 lifecycle set NODE configure, then activate;
    the plant also takes a call of its ~/start service, std_srvs/Trigger, which does both).
    May be set until the node's first sample (experiment sets it to false on every node and
    drives the transitions itself).
after_run:
  type: string
  default_value: idle                   # idle | hold (final state every hold_publish_period) | exit
  nodes: [plant]
  run_control: true
  read_only: true
  validation:
    one_of<>: [[idle, hold, exit]]
  description: >-
    What the plant does after the last sample. idle: stays up (services, parameters,
    /diagnostics) and publishes nothing more; hold: publishes the final joint state every
    hold_publish_period s, so that viewers and robot_state_publisher stay live; exit: the
    process ends with code 0 once its subscribers have what it published.
hold_publish_period:
  type: double
  default_value: 0.1                    # s
  nodes: [plant]
  run_control: true
  unit: s
  read_only: true
  validation:
    gt_eq<>: [0.01]
    lt_eq<>: [3600.0]
  description: >-
    Wall-clock interval of the final joint state with after_run hold. At least 10 ms: a
    shorter one is a timer that keeps a (real-time) thread busy.
start_settle_time:
  type: double
  default_value: 0.5                    # s after the graph is connected
  nodes: [plant]
  run_control: true
  unit: s
  read_only: true
  validation:
    bounds<>: [0.0, 60.0]
  description: >-
    With autostart, wall time to wait after the graph is connected before sample 0; also the
    time a required_subscriber that reports no progress (ros2 bag) is given once the plant's
    writers have matched it.
lock_step_timeout:
  type: double
  default_value: 5.0                    # s of wall time for a command before aborting
  nodes: [plant]
  unit: s
  read_only: true
  validation:
    gt<>: [0.0]
    lt_eq<>: [3600.0]
  description: >-
    lock_step: wall time the plant waits for the command answering a state; past it the
    experiment is aborted with an error (exit code 1) instead of waiting forever.
command_timeout_periods:
  type: int
  default_value: 5                      # real_time: safe torque off after 5 periods silent
  nodes: [plant]
  read_only: true
  validation:
    bounds<>: [1, 100000]
  description: >-
    real_time: with no valid command for this many of its periods the plant applies zero torque
    (safe torque off) until commands return. Counted in the plant's own periods, so a stall of
    the host that delays plant and controller alike does not trip it.
start_lead_periods:
  type: int
  default_value: 300                    # real_time: sample 0 comes 0.3 s after the start
  nodes: [plant]
  read_only: true
  validation:
    bounds<>: [0, 100000]
  description: >-
    real_time: on its start the plant announces the stamp of sample 0 (latched, on
    ~/run_start) this many periods ahead of it, and publishes sample 0 then. The trajectory
    sends its first setpoints in that lead, so the controller has setpoint 0 when sample 0
    comes and answers it in its own period; with 0, sample 0 goes out at once and the first
    setpoints follow it by the trajectory's and the controller's hops (several periods,
    counted against command_timeout_periods). The lead must also cover a trajectory that has
    not yet discovered the plant's writers when the run starts: it gets t0 once it has (here
    70-165 ms after the start in 6 of 90 runs, against 13-15 ms otherwise).
catch_up_share:
  type: double
  default_value: 0.1                    # real_time: of each period, for a stall's backlog
  nodes: [plant, trajectory]
  read_only: true
  validation:
    bounds<>: [0.0, 1.0]
  description: >-
    real_time: after a stall (the host, or a publish that blocked), each period spends at most
    this share of itself (but at least two steps: its own and one of the backlog, so the
    backlog always shrinks) working off the periods it fell behind:
    the plant integrates them, the trajectory publishes their setpoints; the rest follows in
    the next periods. So catching up never holds a CPU at real-time priority (2 s behind at
    1 ms is 2000 steps), whatever the host's speed, and nothing is skipped: the plant's
    samples lag the clock meanwhile (counted as catch_up_periods).
state_timeout_periods:
  type: int
  default_value: 5                      # real_time: input stale after 5 periods silent
  nodes: [controller]
  read_only: true
  validation:
    bounds<>: [1, 100000]
  description: >-
    real_time: with no joint state for this many periods the controller reports its input stale
    on /diagnostics (it commands only in answer to a state, so it stops commanding); checked
    every half timeout, so reported within 1.5 timeouts.
loop_criteria:
  min_in_time_share:
    type: double
    default_value: 0.95                 # real_time: commands before the next deadline
    nodes: [plant]
    read_only: true
    validation:
      bounds<>: [0.0, 1.0]
    description: >-
      real_time: a run whose share of periods answered by a command before the next deadline
      (in_time_share) is below this failed its loop: experiment exits 1 and report says so.
      The floor of two rclpy processes on these 2-core hosts keeps 93-99 % (bench/rt_floor.py).
  max_missed_periods:
    type: int
    default_value: 0                    # real_time
    nodes: [plant]
    read_only: true
    validation:
      gt_eq<>: [0]
    description: >-
      real_time: more deadlines missed than this (the plant woke after a later deadline had
      passed) fail the run's loop.
  max_torque_off_periods:
    type: int
    default_value: 0                    # real_time
    nodes: [plant]
    read_only: true
    validation:
      gt_eq<>: [0]
    description: >-
      real_time: more periods in safe torque off than this (no valid command for
      command_timeout_periods, an intruder, a runaway) fail the run's loop.
  max_tracking_error:
    type: double
    default_value: 0.02                 # m, largest |x_d - x| (the paper's law: about 5 mm)
    nodes: [plant]
    unit: m
    read_only: true
    validation:
      gt<>: [0.0]
    description: >-
      Any time mode: a largest tracking error |x_d - x| (from the controller's measured error)
      above this fails the run. The paper's law keeps about 5 mm on the default path.
late_period_tolerance:
  type: double
  default_value: 0.5                    # real_time: late if woken > 0.5 T after a deadline
  nodes: [plant]
  read_only: true
  validation:
    bounds<>: [0.0, 100.0]
  description: >-
    real_time: a period counts as late when the plant wakes more than this fraction of a period
    after its deadline.

scheduling:
  policy:
    type: string
    default_value: auto                 # top priority); controller and trajectory go below it
    nodes: [graph, recorder]
    run_control: true
    read_only: true
    validation:
      one_of<>: [[auto, other, fifo, rr]]
    description: >-
      Linux scheduling policy of the node's process, given to every thread (the DDS threads
      included) once the node is built: other (SCHED_OTHER, time sharing), fifo (SCHED_FIFO), rr
      (SCHED_RR).
      auto: fifo in real_time, other (left alone) in lock_step. The composed executable uses the
      plant's values. recorder: the bag recorder of the experiment tool (and of the recorder
      executable), applied to its recording threads only, below the loop's priorities and above
      every normal process. Refused (no CAP_SYS_NICE, rtprio limit 0): one warning, the node
      runs on with what it has, unless scheduling.required.
  priority:
    type: int
    default_value: 80
    node_defaults: {controller: 75, recorder: 10, trajectory: 70}
    nodes: [graph, recorder]
    run_control: true
    read_only: true
    validation:
      bounds<>: [1, 99]
    description: >-
      Static priority under fifo or rr (99 highest; the kernel's own real-time threads run at 50
      on PREEMPT_RT, 99 for watchdogs). Ignored under other.
  cpus:
    type: string
    default_value: auto
    node_defaults: {recorder: ''}
    nodes: [graph, recorder]
    run_control: true
    read_only: true
    description: >-
      CPUs the process may run on, in the Linux list format ('1', '0,1', '2-3'); empty to leave
      the affinity alone. Each must exist on this machine. auto: under fifo or rr the plant
      takes the last CPU the process may use and the other nodes the one before it (so plant and
      controller never share a core and no message between them has to wake a CPU that the other
      one's work is on); left alone under other or with a single CPU. The node's loop thread is
      kept there; once the node is built, the library's threads (Fast DDS's) may run on every
      CPU the process was started with, so that one of them spinning on a lock another holds
      cannot keep that other off its only CPU.
  lock_memory:
    type: string
    default_value: auto
    node_defaults: {recorder: unlocked}
    nodes: [graph, recorder]
    run_control: true
    read_only: true
    validation:
      one_of<>: [[auto, locked, unlocked]]
    description: >-
      locked: mlockall(MCL_CURRENT | MCL_FUTURE) before rclpy.init, so that no page fault stalls
      a period; auto: locked under fifo or rr, else unlocked.
  cpu_idle:
    type: string
    default_value: auto
    node_defaults: {recorder: default}
    nodes: [graph, recorder]
    run_control: true
    read_only: true
    validation:
      one_of<>: [[auto, poll, default]]
    description: >-
      poll: hold a 0 us CPU latency request (/dev/cpu_dma_latency) while the node runs, so that
      idle CPUs poll instead of entering an idle state whose exit delays every wake-up (in a
      virtual machine, halting exits to the host: the state-to-command round trip halves here);
      it burns the idle CPU time of the whole machine while held. default: leave the idle states
      alone. auto: poll under fifo or rr.
  cpu_time_limit:
    type: double
    default_value: 0.0                  # s without blocking before SIGXCPU; 0: no limit
    nodes: [graph, recorder]
    run_control: true
    unit: s
    read_only: true
    validation:
      bounds<>: [0.0, 3600.0]
    description: >-
      Under fifo or rr, the CPU time one thread may use without blocking before the kernel ends
      the process (RLIMIT_RTTIME: SIGXCPU, SIGKILL a second later); 0 for no limit. A guard
      against a thread spinning out of control (as Fast DDS's shared-memory transport can when a
      reader's port stays full) starving the machine. Off by default: a saturated loop (a loaded
      host, every period's work near 1 ms) does not block either, and in real-time runs
      some thread of the trajectory and of the controller (not their loops, which wait
      between messages) reached 1 s and 5 s without blocking.
  threads:
    type: string
    default_value: process              # process (DDS threads too) | loop (the loop's thread)
    nodes: [graph, recorder]
    run_control: true
    read_only: true
    validation:
      one_of<>: [[loop, process]]
    description: >-
      Which threads get the policy and priority under fifo or rr, once the node is built. loop:
      only the thread that runs the node's loop, so that the threads Fast DDS starts
      (reception, events, the asynchronous writer) keep normal scheduling and a library thread
      that spins cannot hold a CPU against every normal process. process: every thread, the
      DDS threads included (and those they start later). Either way Fast DDS's threads share
      one policy and priority: with its events thread below its asynchronous writer thread, the
      writer spins on a lock the events thread holds (BENCHMARKS.md, the latency tail traced).
  runaway_budget:
    type: double
    default_value: 0.9                  # CPUs the real-time threads may use together ...
    node_defaults: {recorder: 1.5}
    nodes: [graph, recorder]
    run_control: true
    unit: CPUs
    read_only: true
    validation:
      bounds<>: [0.05, 64.0]
    description: >-
      Under fifo or rr, the CPU time the process's real-time threads may use together over
      runaway_window (in CPUs: 1.0 is one whole core). Above it the process's watchdog (a
      separate process at the top priority) demotes every thread to SCHED_OTHER; the plant goes
      to safe torque off, the node reports it on /diagnostics and the experiment fails naming
      the process. A healthy 1 ms loop uses a fraction of a core; a thread spinning in a
      library uses all of one.
  runaway_window:
    type: double
    default_value: 0.2                  # ... over this many s, or the watchdog demotes them
    nodes: [graph, recorder]
    run_control: true
    unit: s
    read_only: true
    validation:
      bounds<>: [0.02, 10.0]
    description: >-
      The window over which runaway_budget is measured; the watchdog looks every tenth of it,
      so a runaway holds a CPU for at most about 1.1 windows.
  runaway_starvation:
    type: double
    default_value: 0.25                 # s a normal process may wait for a CPU, at most
    nodes: [graph, recorder]
    run_control: true
    unit: s
    read_only: true
    validation:
      bounds<>: [0.0, 60.0]
    description: >-
      Under fifo or rr, the watchdog also demotes the process when a normal-priority canary of
      its own (a process that sleeps 10 ms at a time, on any CPU) has not run for this long
      while the process's real-time threads used at least a sixth of runaway_budget: on a host
      too slow for the loop the real-time threads of several processes take every CPU while
      none alone exceeds the budget. 0: off.
  runaway_startup_window:
    type: double
    default_value: 10.0                 # s: the window until the loop runs (start-up is busy)
    nodes: [graph, recorder]
    run_control: true
    unit: s
    read_only: true
    validation:
      bounds<>: [0.02, 600.0]
    description: >-
      The window of runaway_budget from the process's start until its loop runs: start-up
      (imports, rclpy.init, building the nodes) keeps a CPU busy for a while, legitimately; a
      process that stays at the budget for this long before its loop runs is demoted too.
  required:
    type: bool
    default_value: false
    nodes: [graph, recorder]
    run_control: true
    read_only: true
    description: >-
      true: a refused scheduling request (policy, priority, cpus or memory lock) stops the node
      with exit code 2 instead of a warning.
deadline_spin_margin:
  type: double
  default_value: 0.00015                # real_time: s polled before each deadline
  nodes: [plant]
  unit: s
  read_only: true
  validation:
    bounds<>: [0.0, 0.01]
  description: >-
    real_time: the plant sleeps (handling messages) until this long before each absolute
    deadline k T of CLOCK_MONOTONIC and polls the executor for the rest, so it wakes on time
    although the kernel's sleep wakes up to a few hundred us late. The busy part of a period is
    bounded by this margin.
clock_period_samples:
  type: int
  default_value: 1                      # lock_step: /clock on every n-th sample
  nodes: [plant, trajectory]
  unit: samples
  read_only: true
  validation:
    bounds<>: [1, 1000]
  description: >-
    lock_step: /clock is published on every n-th sample (1 = every sample). Nodes take their
    time from the stamps, not from /clock; fewer clock messages make a period cheaper.
    lookahead_samples must be at least this. A bag's receive times (simulated time) then advance
    in steps of n periods; the message stamps are exact.
setpoint_batch_samples:
  type: int
  default_value: 5                      # real_time: setpoints go out every 5 periods
  nodes: [trajectory]
  unit: samples
  read_only: true
  validation:
    bounds<>: [1, 1000]
  description: >-
    real_time: the trajectory wakes every this many periods and publishes the setpoints up to
    lookahead_samples ahead in one batch (1: every period). lookahead_samples must be at least
    this.
setpoint_phase:
  type: double
  default_value: 0.5                    # real_time: half a period after the plant's deadline
  nodes: [trajectory]
  unit: periods
  read_only: true
  validation:
    bounds<>: [0.0, 1.0]
  description: >-
    real_time: where in the period the trajectory's batches go out, as a fraction of the period
    after the plant's deadline; the middle of the period is where the loop has its slack (the
    command has come back, the next state is not due).
lookahead_samples:
  type: int
  default_value: 50                     # setpoints published ahead of the clock
  nodes: [trajectory]
  read_only: true
  validation:
    bounds<>: [1, 100000]
  description: >-
    Setpoints are published this many samples ahead of the clock, so the controller always holds
    the setpoint of the state it receives and no per-step hop is added.
control_law:
  type: string
  default_value: chattering_free_smc
  nodes: [controller]
  read_only: true
  description: >-
    The control law the controller runs: a module of scara_smc/core/laws (its equations in
    <control_law>.py) or a law another package registers (entry point group scara_smc.laws).
    Its gains are the parameters named <control_law>.*.
nominal_configuration:
  type: double_array
  default_value: [0.0, 1.5707963267948966]  # rad: Mn = diag of Lambda here (eq. 57)
  nodes: [controller]
  unit: rad
  read_only: true
  validation:
    fixed_size<>: [2]
    element_bounds<>: [-6.283185307179586, 6.283185307179586]
  description: >-
    Joint angles where the nominal inertia Mn is the diagonal of the task-space inertia (eq.
    57); the paper uses (0, pi/2). Must not be singular.

# The values of each law's gains. The law declares them (type, unit, bounds, meaning) on
# its Gains fields (scara_smc/core/laws/gains.py); here they get their values only.
chattering_free_smc:                    # eq. (60)
  sliding_slope: {default_value: [100.0, 80.0]}   # c11, c22, 1/s
  lyapunov_rate: {default_value: [1.5, 15.0]}     # d11, d22, 1/s
  update_gain: {default_value: [0.05, 0.065]}     # k11, k22
  force_limit: {default_value: [150.0, 150.0]}    # N, bound of sat[.] on Fx, Fy
sign_smc:                               # conventional SMC on the same surface (chatters)
  sliding_slope: {default_value: [100.0, 80.0]}   # 1/s
  switching_gain: {default_value: [40.0, 40.0]}   # eta, N
  force_limit: {default_value: [150.0, 150.0]}    # N
boundary_layer_smc:                     # the same with sat(sigma / phi)
  sliding_slope: {default_value: [100.0, 80.0]}   # 1/s
  switching_gain: {default_value: [40.0, 40.0]}   # eta, N
  boundary_layer: {default_value: [0.05, 0.05]}   # phi, m/s
  force_limit: {default_value: [150.0, 150.0]}    # N
cartesian_pd:
  stiffness: {default_value: [5000.0, 20000.0]}   # Kp, N/m
  damping: {default_value: [150.0, 600.0]}        # Kd, N s/m
  force_limit: {default_value: [150.0, 150.0]}    # N
computed_torque:                        # operational-space, with its own model of the arm
  stiffness: {default_value: [900.0, 900.0]}      # Kp, 1/s^2 (30 rad/s)
  damping: {default_value: [60.0, 60.0]}          # Kd, 1/s
  model_inertia_scale: {default_value: 1.0}       # 1 = the nominal arm's p1, p2, p3
  force_limit: {default_value: [150.0, 150.0]}    # N
