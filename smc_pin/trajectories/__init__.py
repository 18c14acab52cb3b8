"""Joint-space reference trajectories with analytic velocity and acceleration.

Every trajectory is a `JointTrajectory`: calling it at a time `t` [s] gives a
`JointReference` `(q (nq,), v (nv,), a (nv,))`, built from a tangent offset at a base
configuration so that models with continuous joints (`nq != nv`) are handled exactly.
"""

from __future__ import annotations

from smc_pin.trajectories.base import JointReference, JointTrajectory
from smc_pin.trajectories.cartesian import (
    CartesianReference,
    CartesianTrajectory,
    CircleTrajectory,
    FigureEightTrajectory,
    HeldOrientation,
    LineTrajectory,
    OrientationProfile,
    SlerpOrientation,
    frame_pose,
    start_at_frame,
)
from smc_pin.trajectories.joint import (
    PaperTrajectory,
    QuinticTrajectory,
    SinusoidTrajectory,
    WaypointTrajectory,
)

__all__ = [
    "CartesianReference",
    "CartesianTrajectory",
    "CircleTrajectory",
    "FigureEightTrajectory",
    "HeldOrientation",
    "JointReference",
    "JointTrajectory",
    "LineTrajectory",
    "OrientationProfile",
    "PaperTrajectory",
    "QuinticTrajectory",
    "SinusoidTrajectory",
    "SlerpOrientation",
    "WaypointTrajectory",
    "frame_pose",
    "start_at_frame",
]
