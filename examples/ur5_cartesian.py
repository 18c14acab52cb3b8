"""UR5 (6 joints, square Jacobian) in pose mode: a 10 cm circle at 0.5 Hz, unknown 1 kg payload.

Run `python examples/ur5_cartesian.py [--short]`.
"""

from _cartesian_tracking import main

main("ur5", mode="pose", trajectory="circle", radius=0.05, frequency=0.5, payload_kg=1.0)
