"""Names the graph and its tools share, without ROS: topics, the nodes' statuses on
/diagnostics, the recorder's progress topic, and the signal on which a node writes its
threads' stacks.

Topic names are relative, so that a namespace or a remap moves the whole graph; a name
'<node>/...' is that node's private topic (published as '~/...', see private()).
"""
from __future__ import annotations

import signal

JOINT_STATES = 'joint_states'
TRUE_JOINT_STATES = 'plant/true_joint_states'
SETPOINT_POSE = 'setpoint/pose'
SETPOINT_TWIST = 'setpoint/twist'
JOINT_COMMANDS = 'joint_commands'
EFFORT_CONTROLLER_COMMANDS = 'effort_controller/commands'
FORCE = 'controller/force'
SLIDING_SURFACE = 'controller/sliding_surface'
TRACKING_ERROR = 'controller/tracking_error'
CLOCK = '/clock'
DIAGNOSTICS = '/diagnostics'
ROBOT_DESCRIPTION = 'robot_description'
PLANT_MARKERS = 'plant/markers'
TRAJECTORY_MARKERS = 'trajectory/markers'
TRAJECTORY_PATH_MARKERS = 'trajectory/path_markers'
COMMAND_TOPICS = {'joint_state': JOINT_COMMANDS,
                  'float64_multi_array': EFFORT_CONTROLLER_COMMANDS}


def private(topic: str) -> str:
    """The node's own name for one of its topics above: 'plant/true_joint_states' ->
    '~/true_joint_states', so that the topic follows the node when it is renamed
    (``-r __node:=arm``: /arm/true_joint_states). The names above are what the others
    subscribe to with the default node names."""
    return '~/' + topic.split('/', 1)[1]


def of_node(node: str, topic: str) -> str:
    """One of the private topics above as the node named ``node`` publishes it:
    ('/arm', 'plant/run_complete') -> '/arm/run_complete'."""
    return f"{node.rstrip('/')}/{topic.split('/', 1)[1]}"


# custom_data entry of a bag's metadata.yaml: the run's parameters by node, YAML
PARAMETERS_KEY = 'scara_smc.parameters'

RECORDER_PROGRESS = 'progress'  # the recorder's ~/progress, std_msgs/UInt64
# std_msgs/UInt64, latched (transient local): the samples the plant published, once the last
# is out; what tells a supervisor the run is over
RUN_COMPLETE = 'plant/run_complete'
# builtin_interfaces/Time, latched: real_time, the stamp of sample 0, announced by the plant
# start_lead_periods ahead of it, so that the trajectory's first setpoints come first
RUN_START = 'plant/run_start'
# the plant's ~/start answer (success false) when its run is already under way
ALREADY_STARTED = 'already started'

# --- statuses on /diagnostics ------------------------------------------------------------------
# A status is named '<node>: <task>' after the node's fully qualified name without its leading
# '/', as diagnostic_updater prefixes its tasks: 'plant: loop' in the default graph,
# 'arm1/plant: loop' under -r __ns:=/arm1, 'arm: loop' under -r __node:=arm.
LOOP_TASK = 'loop'
SETPOINTS_TASK = 'setpoints'
SCHEDULING_TASK = 'scheduling'


def status_name(node: str, task: str) -> str:
    """'<node>: <task>' for a node name or fully qualified name ('/arm1/plant')."""
    return f"{node.lstrip('/')}: {task}"


PLANT_LOOP = status_name('plant', LOOP_TASK)  # the default graph's
TRAJECTORY_SETPOINTS = status_name('trajectory', SETPOINTS_TASK)
CONTROLLER_LOOP = status_name('controller', LOOP_TASK)
LOOP_STATUSES = (PLANT_LOOP, TRAJECTORY_SETPOINTS, CONTROLLER_LOOP)


def scheduling_status_name(kind: str) -> str:
    """'plant: scheduling': what the process of node ``kind`` got from the kernel."""
    return status_name(kind, SCHEDULING_TASK)


# On this signal a node writes every thread's Python stack to stderr (its log under
# experiment), from a C handler that needs neither the GIL nor the main thread: experiment
# sends it to a node that has not exited when asked, before SIGKILL, so a hang says where.
STACKS_SIGNAL = signal.SIGUSR1
