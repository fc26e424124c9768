"""Homogeneous transforms and joint generators: the small geometry the model is built from (numpy only).

transform, rot_x, rot_z, trans and inverse_transform also take `xp=sympy` (any namespace with cos, sin and eye):
the closed forms (robot_dynamics.symbolic) build the same frames from exact numbers and symbols.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

Matrix = NDArray[np.float64]

REVOLUTE = 0
PRISMATIC = 1


def skew(v: ArrayLike) -> Matrix:
    """[v]×, the 3x3 matrix with [v]× u = v × u."""
    x, y, z = np.asarray(v, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rpy_matrix(rpy: ArrayLike) -> Matrix:
    """R = Rz(yaw) Ry(pitch) Rx(roll), URDF's fixed-axis roll-pitch-yaw convention."""
    r, p, y = np.asarray(rpy, dtype=float)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def transform(rotation: ArrayLike | None = None, translation: ArrayLike | None = None, *, xp: Any = np) -> Matrix:
    """The 4x4 homogeneous transform [[R, p], [0, 1]]."""
    T = xp.eye(4)
    if rotation is not None:
        T[:3, :3] = rotation
    if translation is not None:
        T[:3, 3] = translation
    return T


# The literals are integers so that with xp=sympy the frames stay exact; numpy stores them as the same floats.
def rot_x(angle: float, *, xp: Any = np) -> Matrix:
    """Rotation about x by `angle` as a 4x4 transform."""
    c, s = xp.cos(angle), xp.sin(angle)
    return transform([[1, 0, 0], [0, c, -s], [0, s, c]], xp=xp)


def rot_z(angle: float, *, xp: Any = np) -> Matrix:
    """Rotation about z by `angle` as a 4x4 transform."""
    c, s = xp.cos(angle), xp.sin(angle)
    return transform([[c, -s, 0], [s, c, 0], [0, 0, 1]], xp=xp)


def trans(x: float = 0, y: float = 0, z: float = 0, *, xp: Any = np) -> Matrix:
    """Pure translation as a 4x4 transform."""
    return transform(translation=[x, y, z], xp=xp)


def inverse_transform(T: Matrix, *, xp: Any = np) -> Matrix:
    """T⁻¹ = [[Rᵀ, −Rᵀp], [0, 1]] for a rigid transform."""
    R, p = T[:3, :3], T[:3, 3]
    return transform(R.T, -R.T @ p, xp=xp)


def generator(kind: int, axis: ArrayLike) -> Matrix:
    """Q: the 4x4 derivative operator of a joint about/along a unit `axis`.

    [[skew(a), 0], [0, 0]] for a revolute joint, [[0, a], [0, 0]] for a prismatic one.
    """
    Q = np.zeros((4, 4))
    if kind == REVOLUTE:
        Q[:3, :3] = skew(axis)
    else:
        Q[:3, 3] = axis
    return Q


def joint_motion(kind: int, axis: ArrayLike, q: float) -> Matrix:
    """exp(Q q): rotation by q about `axis` (Rodrigues) or translation by q along it."""
    a = np.asarray(axis, dtype=float)
    if kind == PRISMATIC:
        return trans(*(a * q))
    K = skew(a)
    return transform(np.eye(3) + np.sin(q) * K + (1.0 - np.cos(q)) * (K @ K))
