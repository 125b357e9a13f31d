"""Forward and inverse kinematics of a serial chain read from the robot's URDF (numpy only, no simulator)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from binpick.core.errors import BinpickError
from binpick.core.geometry import snap


def urdf_origin(el) -> tuple[list[float], list[float]]:
    """A URDF <origin> element's xyz and rpy; absent, the identity."""
    if el is None:
        return [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
    xyz = [float(x) for x in el.get("xyz", "0 0 0").split()]
    rpy = [float(x) for x in el.get("rpy", "0 0 0").split()]
    return xyz, rpy


def _origin(el) -> np.ndarray:
    T = np.eye(4)
    if el is None:
        return T
    xyz, rpy = urdf_origin(el)
    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    T[:3, 3] = xyz
    return T


@dataclass
class Chain:
    """Joints from the base link to a tip link: fixed transforms, then a rotation about an axis."""

    origins: list[np.ndarray]  # per joint, parent-to-joint transform
    axes: list[np.ndarray | None]  # None for a fixed joint
    names: list[str]
    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def from_urdf(cls, path: str | Path, tip_link: str, joint_names: list[str]) -> Chain:
        root = ET.parse(path).getroot()
        by_child = {j.find("child").get("link"): j for j in root.iter("joint")}
        joints = []
        link = tip_link
        while link in by_child:
            j = by_child[link]
            joints.append(j)
            link = j.find("parent").get("link")
        joints.reverse()
        origins, axes, names, lower, upper = [], [], [], [], []
        for j in joints:
            origins.append(_origin(j.find("origin")))
            if j.get("type") in ("revolute", "continuous"):
                axis = j.find("axis")
                axes.append(np.array([float(x) for x in (axis.get("xyz") if axis is not None else "1 0 0").split()]))
                names.append(j.get("name"))
                soft = j.find("safety_controller")
                lim = j.find("limit")
                src = soft if soft is not None and soft.get("soft_lower_limit") else lim
                key = "soft_lower_limit" if src is soft else "lower"
                lower.append(float(src.get(key)))
                upper.append(float(src.get(key.replace("lower", "upper"))))
            else:
                axes.append(None)
        if names != list(joint_names):
            raise BinpickError(f"URDF chain to {tip_link} has joints {names}, config lists {joint_names}")
        return cls(origins, axes, names, np.array(lower), np.array(upper))

    def fk_all(self, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tip transform, plus each moving joint's world position and axis (for the Jacobian)."""
        T = np.eye(4)
        positions = np.empty((len(self.names), 3))
        axes = np.empty((len(self.names), 3))
        k = 0
        for origin, axis in zip(self.origins, self.axes):
            T = T @ origin
            if axis is not None:
                positions[k] = T[:3, 3]
                axes[k] = T[:3, :3] @ axis
                T = T @ _axis_rotation(axis, q[k])
                k += 1
        return T, positions, axes

    def fk(self, q) -> np.ndarray:
        return self.fk_all(q)[0]

    def jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        T, positions, axes = self.fk_all(q)
        J = np.empty((6, len(positions)))
        J[:3] = np.cross(axes, T[:3, 3] - positions).T
        J[3:] = axes.T
        return T, J


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Homogeneous rotation about a unit axis (Rodrigues)."""
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    C = 1 - c
    R = np.eye(4)
    R[:3, :3] = [
        [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
        [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
        [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
    ]
    return R


def _log_rotation(R: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix."""
    cos = np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)
    angle = np.arccos(cos)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-6:
        return v / 2
    if np.pi - angle < 1e-4:  # near a half turn the skew part vanishes: R + I = 2 a a^T
        M = R + np.eye(3)
        col = M[:, np.argmax(np.diag(M))]
        return col / np.linalg.norm(col) * angle
    return v * angle / (2 * np.sin(angle))


def pose_error(T: np.ndarray, target: np.ndarray) -> np.ndarray:
    dp = target[:3, 3] - T[:3, 3]
    dr = _log_rotation(target[:3, :3] @ T[:3, :3].T)
    return np.concatenate([dp, dr])


def solve_ik(
    chain: Chain,
    target: np.ndarray,
    seed_q: np.ndarray,
    rng: np.random.Generator,
    rest_q: np.ndarray | None = None,
    pos_tol: float = 0.002,
    rot_tol: float = 0.02,
    restarts: int = 3,
    iters: int = 80,
) -> np.ndarray | None:
    """Damped least squares with joint limits, pulled towards `rest_q` in the null space.

    Tries the seed first, then random restarts; returns None when no solution is within tolerance. The
    target and the solution are snapped, so that BLAS and sin/cos rounding noise never reaches the arm.
    """
    target = snap(target)
    rest_q = seed_q if rest_q is None else rest_q
    margin = 1e-3
    lo, hi = chain.lower + margin, chain.upper - margin
    starts = [np.clip(seed_q, lo, hi)]
    for _ in range(restarts):
        starts.append(np.clip(rest_q + rng.normal(0, 0.5, len(rest_q)), lo, hi))
    lam = 0.05
    for q in starts:
        q = q.copy()
        for _ in range(iters):
            T, J = chain.jacobian(q)
            err = pose_error(T, target)
            if np.linalg.norm(err[:3]) < pos_tol and np.linalg.norm(err[3:]) < rot_tol:
                return snap(q)
            bias = 0.1 * (rest_q - q)
            JJt = J @ J.T
            dq = J.T @ np.linalg.solve(JJt + lam**2 * np.eye(6), err)
            dq += bias - J.T @ np.linalg.solve(JJt + 1e-9 * np.eye(6), J @ bias)  # bias in the null space
            step = np.max(np.abs(dq))
            if step > 0.3:
                dq *= 0.3 / step
            q = np.clip(q + dq, lo, hi)
    return None
