"""UR5 joint tracking with `JointSMC.auto` and an unknown 2 kg payload 5 cm past the wrist.

Run `python examples/ur5_joint_tracking.py [--short] [--out DIR]`.
"""

from _joint_tracking import main

main("ur5")
