"""The plant's reading of torque commands: the controller's own messages at their offsets
(scara_smc.nodes.wire), any other message deserialized and checked (MessageError naming
what is wrong)."""
from __future__ import annotations

from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from scara_smc.nodes import wire
from scara_smc.nodes.messages import (
    MessageError,
    finite_values,
    ordered_joint_values,
    to_ns,
)


class CommandReader:
    """Commands of ``command_interface`` for ``joint_names``: ``msg_type`` is what the
    subscription takes; ``read(raw)`` is (torque N m in joint_names order, the stamp of the
    sample it answers, ns, or None for an array command, which answers the latest)."""

    def __init__(self, command_interface: str, joint_names: list[str]) -> None:
        self.joint_names = joint_names
        if command_interface == 'joint_state':
            self.msg_type: type = JointState
            self._layout = wire.joint_command(joint_names)
            self.read = self._joint_state
        else:
            self.msg_type = Float64MultiArray
            self._layout = wire.array_command(len(joint_names))
            self.read = self._array

    def _joint_state(self, raw: bytes) -> tuple[tuple[float, ...], int | None]:
        if (fast := self._layout.decode(raw)) is not None:  # the controller's shape
            stamp, torque = fast
            return finite_values(torque, 'effort'), stamp
        msg = deserialize_message(raw, JointState)
        return (ordered_joint_values(msg.name, msg.effort, self.joint_names, 'effort'),
                to_ns(msg.header.stamp))

    def _array(self, raw: bytes) -> tuple[tuple[float, ...], int | None]:
        if (fast := self._layout.decode(raw)) is not None:
            return finite_values(fast[1], 'effort'), None
        msg = deserialize_message(raw, Float64MultiArray)
        if len(msg.data) != len(self.joint_names):
            raise MessageError(f'{len(msg.data)} values for {len(self.joint_names)} joints')
        return ordered_joint_values(self.joint_names, msg.data, self.joint_names,
                                    'effort'), None
