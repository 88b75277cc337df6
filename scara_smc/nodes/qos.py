"""QoS profiles of the graph's topics and the flow control between the plant and its recorder."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Samples a real-time writer keeps for a subscriber that falls behind.
REAL_TIME_HISTORY_DEPTH = 1000
# Samples a lock-step writer keeps for a subscriber that falls behind.
LOCK_STEP_HISTORY_DEPTH = 5000
# lock_step: the plant waits while the recorder it was told of (required_subscriber) reports
# more than this many joint states fewer than published (on <recorder>/progress), and the
# recorder reports every RECORDER_PROGRESS_EVERY joint states.
RECORDER_MAX_LAG = 1000
RECORDER_PROGRESS_EVERY = 100
# Until its first per-period message, a recorder says every RECORDER_READY_INTERVAL s
# (progress 0) that its readers of the plant's topics count their writers (the plant's first
# sample waits for it).
RECORDER_READY_INTERVAL = 0.01


def stream_qos(time_mode: str) -> QoSProfile:
    """QoS of the per-period topics: reliable, volatile, KEEP_LAST.

    A writer never waits for a subscriber: once its history is full, the oldest sample is
    overwritten, so a subscriber that stalls (a suspended ``ros2 topic echo``, a node that
    never takes its messages) can only lose samples itself; it cannot block or fail the
    loop. The graph's own subscribers lose nothing for other reasons: in lock-step the
    controller answers every sample before the next, and the plant waits for the recorder
    (RECORDER_MAX_LAG, well inside LOCK_STEP_HISTORY_DEPTH). In real time a second of
    history (REAL_TIME_HISTORY_DEPTH) lets a recorder catch up after the stalls of a shared
    host (tens of ms). Volatile: the graph starts only when every endpoint is matched.
    """
    depth = LOCK_STEP_HISTORY_DEPTH if time_mode == 'lock_step' else REAL_TIME_HISTORY_DEPTH
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def recorder_qos() -> QoSProfile:
    """QoS of a recorder's subscriptions to the per-period topics: reliable and KEEP_ALL,
    so that what was delivered stays until it is taken, however far the recorder falls
    behind (the writers' histories, stream_qos, bound how far that may be)."""
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


PROGRESS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
# robot_description as robot_state_publisher offers it: the last message kept for late joiners
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


# markers come every marker_period_samples: 100 of them outlast the lock-step recorder's
# largest lag (RECORDER_MAX_LAG samples); transient local, so that a viewer started late
# (RViz after the run, with after_run hold) is sent the latest ones at once
MARKER_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
DIAGNOSTICS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
