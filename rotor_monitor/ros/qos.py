"""The QoS of rotor_monitor's topics, in one place for both nodes."""

from __future__ import annotations

from rclpy.qos import HistoryPolicy, qos_profile_sensor_data, QoSProfile, ReliabilityPolicy

#: History depth of the per-block and per-window outputs (/diagnostics, whirl, ...).
OUTPUT_DEPTH = 10
#: History depth of sim/ground_truth (one status per block; a scorer must not lose any).
TRUTH_DEPTH = 100


def stream_qos(reliable: bool, depth: int) -> QoSProfile:
    """
    Return the QoS of the probe stream (``probes`` and ``rotor_state``).

    Parameters
    ----------
    reliable : bool
        Reliable instead of the default sensor-data profile (best effort, volatile).
    depth : int
        History depth (keep last).

    """
    if reliable:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                          reliability=ReliabilityPolicy.RELIABLE)
    return QoSProfile(history=qos_profile_sensor_data.history, depth=depth,
                      reliability=qos_profile_sensor_data.reliability,
                      durability=qos_profile_sensor_data.durability)


def clock_qos() -> QoSProfile:
    """Return the QoS of /clock: reliable, depth 1 (only the newest time matters)."""
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
