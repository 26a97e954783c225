"""The analysis layer: oscillations (period and damping), linearisation, the report's studies and
the figures. Imports the physics layer only (no recording, no ROS).
"""
