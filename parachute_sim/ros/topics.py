"""The node's topic table: every topic it publishes (and records), its message type and offered QoS.

Names are relative to the node (``~/...``) or absolute (``/clock``, ``/diagnostics``). Imports no
rclpy (:func:`qos_profile` imports rclpy.qos when called).
"""

from __future__ import annotations

from parachute_sim.recording.definitions import QosDescription

#: Message type of each state topic, relative names as published by the node.
STATE_TOPICS = {
    "~/load/pose": "geometry_msgs/msg/PoseStamped",
    "~/canopy/pose": "geometry_msgs/msg/PoseStamped",
    "~/load/twist": "geometry_msgs/msg/TwistStamped",
    "~/canopy/twist": "geometry_msgs/msg/TwistStamped",
    "~/state": "std_msgs/msg/Float64MultiArray",
    "~/wind": "geometry_msgs/msg/Vector3Stamped",
}
#: Every topic the node publishes (and records): its message type, relative names as above.
TOPIC_TYPES = {**STATE_TOPICS, "/clock": "rosgraph_msgs/msg/Clock",
               "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
               "~/events": "diagnostic_msgs/msg/DiagnosticStatus"}
#: Offered QoS of each topic: reliable keep-last 10, except /clock (keep-last 1, which serves
#: rclpy's and rclcpp's best-effort time sources and reliable subscribers alike) and the latched
#: ~/events (transient local, the last 1000).
TOPIC_QOS = {name: QosDescription() for name in TOPIC_TYPES}
TOPIC_QOS["/clock"] = QosDescription(depth=1)
TOPIC_QOS["~/events"] = QosDescription(durability="transient_local", depth=1000)


def qos_profile(qos: QosDescription):
    """The rclpy QoS profile (rclpy.qos.QoSProfile) of a topic's QoS description (TOPIC_QOS)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST if qos.history == "keep_last" else HistoryPolicy.KEEP_ALL,
        depth=qos.depth,
        reliability=(ReliabilityPolicy.RELIABLE if qos.reliability == "reliable"
                     else ReliabilityPolicy.BEST_EFFORT),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if qos.durability == "transient_local"
                    else DurabilityPolicy.VOLATILE))


def message_class(type_name: str):
    """The Python class of a message type such as 'geometry_msgs/msg/PoseStamped'."""
    import importlib
    package, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)
