"""visualization_msgs/MarkerArray of the arm, the path and the desired point, for viewers
(RViz, Foxglove) that draw from the topics or from a bag without TF."""
from __future__ import annotations

from typing import Sequence

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

# drawing only: line widths and sphere diameters (m), colours (RGBA)
LINK_WIDTH = 0.03
JOINT_DIAMETER = 0.05
PATH_WIDTH = 0.004
DESIRED_DIAMETER = 0.02
ARM_COLOUR = (0.20, 0.45, 0.80, 1.0)
JOINT_COLOUR = (0.15, 0.15, 0.15, 1.0)
PATH_COLOUR = (0.60, 0.60, 0.60, 0.8)
DESIRED_COLOUR = (0.90, 0.30, 0.10, 1.0)


def _marker(namespace: str, kind: int, frame: str, stamp: Time, scale: float,
            colour: Sequence[float], points: Sequence[Sequence[float]]) -> Marker:
    marker = Marker(ns=namespace, id=0, type=kind, action=Marker.ADD)
    marker.header.frame_id, marker.header.stamp = frame, stamp
    marker.pose.orientation.w = 1.0
    marker.scale.x = marker.scale.y = marker.scale.z = scale
    marker.color = ColorRGBA(r=colour[0], g=colour[1], b=colour[2], a=colour[3])
    marker.points = [Point(x=float(x), y=float(y)) for x, y in points]
    return marker


def arm_markers(points: Sequence[Sequence[float]], frame: str, stamp: Time) -> MarkerArray:
    """The links as a line through base, elbow and tip, and the joints as spheres."""
    return MarkerArray(markers=[
        _marker('arm_links', Marker.LINE_STRIP, frame, stamp, LINK_WIDTH, ARM_COLOUR, points),
        _marker('arm_joints', Marker.SPHERE_LIST, frame, stamp, JOINT_DIAMETER, JOINT_COLOUR,
                points)])


def path_markers(points: Sequence[Sequence[float]], frame: str, stamp: Time) -> MarkerArray:
    """The desired path as a line (published once; markers last until replaced)."""
    return MarkerArray(markers=[
        _marker('path', Marker.LINE_STRIP, frame, stamp, PATH_WIDTH, PATH_COLOUR, points)])


def desired_point_markers(point: Sequence[float], frame: str, stamp: Time) -> MarkerArray:
    """The desired tip position of one sample."""
    return MarkerArray(markers=[
        _marker('desired', Marker.SPHERE_LIST, frame, stamp, DESIRED_DIAMETER, DESIRED_COLOUR,
                [point])])
