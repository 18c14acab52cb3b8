"""Reference trajectories with analytic velocity and acceleration, in joint and task space.

A `JointTrajectory` called at a time `t` [s] gives a `JointReference` `(q (nq,), v (nv,),
a (nv,))`, built from a tangent offset at a base configuration so that models with continuous
joints (`nq != nv`) are handled exactly. A `CartesianTrajectory` gives a `CartesianReference`
`(pose, twist (6,), acceleration (6,))` in LOCAL_WORLD_ALIGNED.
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
