"""Panda (fingers locked) joint tracking with `JointSMC.auto` and an unknown 2 kg payload.

Run `python examples/panda_joint_tracking.py [--short] [--out DIR]`.
"""

from _joint_tracking import main

main("panda")
