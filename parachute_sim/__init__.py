"""parachute_sim: non-linear parachute dynamics after Ludwig & Heins (AGARD Report 444, 1963).

The physics core (parameters, aerodynamics, atmosphere, dynamics, simulator, analysis) imports no ROS;
the node, the recorder and the command line are thin layers over it.
"""

__version__ = "0.1.0"
