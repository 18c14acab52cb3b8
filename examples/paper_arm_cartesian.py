"""The paper's two-link arm in Cartesian space (Sec. IV): its tip on a circle in the x-z plane.

Position mode on the two axes of the arm's plane (a square 2x2 Jacobian, as in the paper's
eqs. 34-36), with an unknown 0.5 kg at the tip. Run `python examples/paper_arm_cartesian.py`.
"""

from _cartesian_tracking import main

main(
    "su_leung_2link",
    mode="position",
    axes=(0, 2),
    plane="xz",
    trajectory="circle",
    radius=0.1,
    frequency=0.5,
    payload_kg=0.5,
)
