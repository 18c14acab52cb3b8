"""Panda (7 joints, redundant) in pose mode: a 10 cm circle at 0.5 Hz with an unknown 1 kg payload.

The null space holds the starting posture. Run `python examples/panda_cartesian.py [--short]`.
"""

from _cartesian_tracking import main

main("panda", mode="pose", trajectory="circle", radius=0.05, frequency=0.5, payload_kg=1.0)
