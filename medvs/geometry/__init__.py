"""Geometry core: SE(3) transforms, θu, twist transforms and exp-map integration."""
from .transforms import (
    T_from_pose,
    homogeneous,
    inverse,
    pose_from_T,
    rotation_from_rpy,
    rotation_from_thetau,
    skew,
    thetau_from_rotation,
    thetau_interaction,
)
from .twist import exp_twist, integrate, log_transform, twist_transform

__all__ = [
    "T_from_pose", "homogeneous", "inverse", "pose_from_T", "rotation_from_rpy",
    "rotation_from_thetau", "skew", "thetau_from_rotation", "thetau_interaction", "exp_twist", "integrate",
    "log_transform", "twist_transform",
]
