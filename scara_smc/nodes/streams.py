"""The topics of the graph that an experiment records, each node's own (the registry's
``streams`` of each NodeSpec: a function of the run's shape), and what a run of a given shape
holds of them."""
from __future__ import annotations

from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from visualization_msgs.msg import MarkerArray

from scara_smc import registry
from scara_smc.names import (
    CLOCK,
    COMMAND_TOPICS,
    DIAGNOSTICS,
    FORCE,
    JOINT_STATES,
    PLANT_MARKERS,
    ROBOT_DESCRIPTION,
    SETPOINT_POSE,
    SETPOINT_TWIST,
    SLIDING_SURFACE,
    TRACKING_ERROR,
    TRAJECTORY_MARKERS,
    TRAJECTORY_PATH_MARKERS,
    TRUE_JOINT_STATES,
)


@dataclass(frozen=True)
class Stream:
    """A topic of the experiment: name, message type, the node that publishes it, and whether
    it has one message per sample (``per_period``; on every ``every``-th sample) or a few at
    its own pace (/diagnostics, every node)."""

    topic: str
    type: type
    publisher: str = ''
    per_period: bool = True
    every: int = 1
    latched: bool = False  # transient local: robot_description

    def expected(self, samples: int) -> int:
        """Messages in a run of ``samples`` samples (samples 0, every, 2 every, ...)."""
        return -(-samples // self.every)


@dataclass(frozen=True)
class RunShape:
    """What the recorded topics depend on: command_interface, lock-step or real time, the
    evaluation streams on every ``evaluation_every``-th sample (evaluation_period_samples),
    /clock on every ``clock_every``-th (clock_period_samples)."""

    command_interface: str = 'joint_state'
    lock_step: bool = True
    evaluation_every: int = 1
    clock_every: int = 1


def plant_streams(shape: RunShape) -> list[Stream]:
    every = shape.evaluation_every
    streams = [Stream(JOINT_STATES, JointState, 'plant'),
               Stream(TRUE_JOINT_STATES, JointState, 'plant', every=every)]
    if shape.lock_step:
        streams.append(Stream(CLOCK, Clock, 'plant', every=shape.clock_every))
    return streams + [
        Stream(ROBOT_DESCRIPTION, String, 'plant', per_period=False, latched=True),
        Stream(PLANT_MARKERS, MarkerArray, 'plant', per_period=False)]


def trajectory_streams(shape: RunShape) -> list[Stream]:
    return [Stream(SETPOINT_POSE, PoseStamped, 'trajectory'),
            Stream(SETPOINT_TWIST, TwistStamped, 'trajectory'),
            Stream(TRAJECTORY_MARKERS, MarkerArray, 'trajectory', per_period=False),
            Stream(TRAJECTORY_PATH_MARKERS, MarkerArray, 'trajectory', per_period=False,
                   latched=True)]


def controller_streams(shape: RunShape) -> list[Stream]:
    interface, every = shape.command_interface, shape.evaluation_every
    command_type = JointState if interface == 'joint_state' else Float64MultiArray
    return [Stream(COMMAND_TOPICS[interface], command_type, 'controller'),
            Stream(FORCE, WrenchStamped, 'controller', every=every),
            Stream(SLIDING_SURFACE, Vector3Stamped, 'controller', every=every),
            Stream(TRACKING_ERROR, Vector3Stamped, 'controller', every=every)]


def graph_streams(shape: RunShape) -> list[Stream]:
    """Every registered node's streams (registry order), the plant's joint states first."""
    return [stream for spec in registry.graph_nodes()
            for stream in spec.recorded_streams(shape)]


def experiment_streams(command_interface: str, lock_step: bool,
                       evaluation_every: int = 1, clock_every: int = 1) -> list[Stream]:
    """Every per-period topic of the graph (RunShape's arguments)."""
    shape = RunShape(command_interface, lock_step, evaluation_every, clock_every)
    return [stream for stream in graph_streams(shape) if stream.per_period]


def recorded_streams(command_interface: str, lock_step: bool,
                     evaluation_every: int = 1, clock_every: int = 1) -> list[Stream]:
    """Everything an experiment bag holds: every node's streams, /diagnostics, the robot
    description and the markers (so that a viewer draws the arm from the bag alone)."""
    shape = RunShape(command_interface, lock_step, evaluation_every, clock_every)
    streams = graph_streams(shape)
    return ([s for s in streams if s.per_period]
            + [Stream(DIAGNOSTICS, DiagnosticArray, per_period=False)]
            + [s for s in streams if not s.per_period])
