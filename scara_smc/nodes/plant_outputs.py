"""What the plant publishes: the per-period joint states (as bytes at their offsets,
scara_smc.nodes.wire), /clock in lock-step, the true state for evaluation, the arm's markers,
the URDF, and the run's start and completion (latched)."""
from __future__ import annotations

from typing import Any

from builtin_interfaces.msg import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String, UInt64
from visualization_msgs.msg import MarkerArray

from scara_smc.core.arm import ArmParameters
from scara_smc.core.description import link_points
from scara_smc.names import (
    CLOCK,
    JOINT_STATES,
    PLANT_MARKERS,
    ROBOT_DESCRIPTION,
    RUN_COMPLETE,
    RUN_START,
    TRUE_JOINT_STATES,
    private,
)
from scara_smc.nodes import wire
from scara_smc.nodes.markers import arm_markers
from scara_smc.nodes.messages import to_time
from scara_smc.nodes.qos import LATCHED_QOS, MARKER_QOS
from scara_smc.params.node_parameters import PlantNodeParameters
from scara_smc.rt.plant_loop import Sample


class PlantOutputs:
    """The plant node's publishers (``node``'s), for ``params`` in its time mode: the
    robot description is published at once (as robot_state_publisher offers it, so that one
    on a full install needs no setup)."""

    def __init__(self, node: Any, params: PlantNodeParameters, arm: ArmParameters,
                 description: str, evaluation_every: int) -> None:
        qos, lock_step = node.stream_qos, node.lock_step
        self.state = node.create_publisher(JointState, JOINT_STATES, qos)
        self.true_state = node.create_publisher(JointState, private(TRUE_JOINT_STATES), qos)
        self.clock = node.create_publisher(Clock, CLOCK, qos) if lock_step else None
        self._description = node.create_publisher(String, ROBOT_DESCRIPTION, LATCHED_QOS)
        self._complete = node.create_publisher(UInt64, private(RUN_COMPLETE), LATCHED_QOS)
        self.start = (None if lock_step else
                      node.create_publisher(Time, private(RUN_START), LATCHED_QOS))
        self.markers = node.create_publisher(MarkerArray, private(PLANT_MARKERS), MARKER_QOS)
        self._description.publish(String(data=description))
        self._state_layout = wire.joint_state(list(params.joint_names))
        self._clock_layout = wire.clock()
        self._arm, self._frame = arm, params.frame_id  # the markers' geometry and frame
        self._clock_every = params.clock_period_samples
        self._marker_every = params.marker_period_samples
        self._evaluation_every = evaluation_every
        self.last_state: tuple[int, tuple, tuple] | None = None  # (stamp, q, effort) sent

    @property
    def per_period(self) -> list:
        """The publishers of every period (a reader must match them before sample 0)."""
        return [p for p in (self.state, self.true_state, self.clock) if p]

    @property
    def optional(self) -> list:
        return [p for p in (self.markers, self.start) if p]

    def clock_at(self, stamp_ns: int) -> None:
        if self.clock is not None:
            self.clock.publish(self._clock_layout.encode(stamp_ns))

    def sample(self, index: int, stamp_ns: int, sample: Sample, true_state) -> None:
        """Sample ``index`` as read (``true_state``: the arm's, on every
        evaluation_period_samples.<time_mode>-th published sample), and its markers."""
        self.state.publish(self._state_layout.encode(
            stamp_ns, sample.position, sample.velocity, sample.effort))
        self.last_state = (stamp_ns, sample.position, sample.effort)
        if self._marker_every and index % self._marker_every == 0:
            self._publish_markers(sample.position, stamp_ns)
        if sample.ordinal % self._evaluation_every == 0:
            self.true_state.publish(self._state_layout.encode(
                stamp_ns, true_state.q, true_state.qd, sample.effort))

    def clock_due(self, index: int) -> bool:
        """lock-step: /clock goes out on every clock_period_samples-th sample."""
        return self.clock is not None and index % self._clock_every == 0

    def held(self, stamp_ns: int) -> None:
        """after_run hold: the last joint state again at ``stamp_ns``, at rest."""
        if self.last_state is None:
            return
        _, position, effort = self.last_state
        self.last_state = (stamp_ns, position, effort)
        self.state.publish(self._state_layout.encode(stamp_ns, position,
                                                     (0.0,) * len(position), effort))
        if self._marker_every:  # the arm at rest, for a viewer that comes after the run
            self._publish_markers(position, stamp_ns)

    def _publish_markers(self, position, stamp_ns: int) -> None:
        self.markers.publish(arm_markers(link_points(self._arm, position), self._frame,
                                         to_time(stamp_ns)))

    def run_start(self, origin_ns: int) -> None:
        """real time: the stamp t0 of sample 0, ahead of it."""
        if self.start is not None:
            self.start.publish(to_time(origin_ns))

    def run_complete(self, samples: int) -> None:
        self._complete.publish(UInt64(data=samples))
