"""The recording layer: MCAP files in rosbag2's format and runs read back from them.

Modules, one idea each: :mod:`~parachute_sim.recording.container` (the MCAP container writer),
:mod:`~parachute_sim.recording.definitions` (message definitions, type hashes, QoS),
:mod:`~parachute_sim.recording.rosbag2` (the recorder with rosbag2's profile and salvage after
storage faults), :mod:`~parachute_sim.recording.reader` (reading, also truncated files) and
:mod:`~parachute_sim.recording.runs` (runs rebuilt from recordings). Imports physics, no rclpy.
"""
