"""The ROS layer: CDR serialization, messages, the topic table, the node's settings, the ROS-free run
core, the rclpy node and its entry point. Only the node and entry modules import rclpy.
"""
