"""parachute_sim: non-linear parachute dynamics after Ludwig & Heins (AGARD Report 444, 1963).

Five layers, imports one way: ``physics`` <- ``analysis`` <- ``recording`` <- ``ros`` <- ``cli``;
``physics``, ``analysis`` and ``recording`` import without rclpy (``test/test_layers.py``).
"""

__version__ = "0.1.0"
