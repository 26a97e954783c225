"""The physics layer: parameters, atmosphere, aerodynamic tables, equations of motion, the model,
integrators, the fixed-step simulator, batch runs and the compiled backend.

Imports nothing of the other layers (and no ROS).
"""
