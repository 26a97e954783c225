"""The recording layer: MCAP files in rosbag2's format (container writer, rosbag2 profile, message
definitions and QoS, reader) and runs read back from them. Imports physics and analysis, no rclpy.
"""
