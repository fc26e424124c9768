"""The drive model: each joint's motor and gearbox as the Robotics Toolbox models them, and its checks.

A value type like those of parts.py; its torque is the model's `drive` term (docs/model.md#drives), beside the
lecture's rigid-body terms, and its armature G² J_m is what a motor sees added to D's diagonal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_dynamics.errors import ModelError
from robot_dynamics.parts import checked_per_joint

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]


@dataclass(frozen=True)
class Drives:
    """Each joint's motor and gearbox, as the Robotics Toolbox models them; (n,) float64 arrays, one per joint.

    The gear ratio G is motor turns per joint turn (its sign is the motor's direction, it is never 0). The rotor
    inertia J_m, the viscous friction B and the Coulomb friction per direction are on the motor side; `armature`
    is inertia given directly on the joint side. Reflected to the joint:

        τ_drive = (armature + G² J_m) q̈ + G² B q̇ + |G| c(q̇),   c = coulomb_positive · tanh(q̇/s) for q̇ ≥ 0,
                                                                   coulomb_negative · tanh(q̇/s) for q̇ < 0,

    s the friction smoothing; both Coulomb values are magnitudes (≥ 0).
    """

    gear_ratio: Vector
    armature: Vector
    rotor_inertia: Vector
    viscous: Vector
    coulomb_positive: Vector
    coulomb_negative: Vector

    FIELDS = ("gear_ratio", "armature", "rotor_inertia", "viscous", "coulomb_positive", "coulomb_negative")

    @classmethod
    def none(cls, n: int) -> Drives:
        """No drives: gear ratio 1, everything else 0."""
        return cls(np.ones(n), *(np.zeros(n) for _ in range(5)))

    @property
    def active(self) -> bool:
        """Whether any joint's drive adds a torque (a gear ratio alone adds none)."""
        return bool(np.any(self.table()))

    @property
    def reflected_armature(self) -> Vector:
        """armature + G² J_m per joint: the drive's inertia seen at the joint, which adds to D's diagonal."""
        return self.armature + self.gear_ratio**2 * self.rotor_inertia

    def table(self) -> Matrix:
        """(n, 4) rows as the compiled kernel reads them: (armature + G² J_m, G² B, |G| c⁺, |G| c⁻)."""
        G = self.gear_ratio
        return np.column_stack(
            [
                self.reflected_armature,
                G**2 * self.viscous,
                np.abs(G) * self.coulomb_positive,
                np.abs(G) * self.coulomb_negative,
            ]
        )

    def torque(self, qd: Vector, qdd: Vector, smoothing: float) -> Vector:
        """τ_drive for one state (n,) or a batch (N, n), in numpy (the reference for the kernel's)."""
        armature, viscous, positive, negative = self.table().T
        coulomb = np.where(qd >= 0.0, positive, negative) * np.tanh(qd / smoothing)
        return armature * qdd + viscous * qd + coulomb


def checked_drives(
    n: int,
    gear_ratio: ArrayLike = 1.0,
    armature: ArrayLike = 0.0,
    rotor_inertia: ArrayLike = 0.0,
    viscous: ArrayLike = 0.0,
    coulomb_positive: ArrayLike = 0.0,
    coulomb_negative: ArrayLike | None = None,
    *,
    joint_names: list[str] | None = None,
    prefix: str = "drive.",
) -> Drives:
    """Drives for n joints, checked: each value a scalar for every joint or one per joint; the gear ratio finite
    and non-zero, the rest ≥ 0. `coulomb_negative` None: the same as `coulomb_positive` (symmetric)."""
    if coulomb_negative is None:
        coulomb_negative = coulomb_positive
    given = dict(
        gear_ratio=gear_ratio,
        armature=armature,
        rotor_inertia=rotor_inertia,
        viscous=viscous,
        coulomb_positive=coulomb_positive,
        coulomb_negative=coulomb_negative,
    )
    values = {key: checked_per_joint(value, n, prefix + key) for key, value in given.items()}

    def joint(k: int) -> str:
        return f"joint '{joint_names[k]}'" if joint_names is not None else f"joint {k + 1}"

    zero = np.flatnonzero(values["gear_ratio"] == 0.0)
    if len(zero):
        raise ModelError(
            f"{prefix}gear_ratio must not be 0 ({joint(int(zero[0]))}): the motor turns the joint through it"
        )
    for key in Drives.FIELDS[1:]:
        negative = np.flatnonzero(values[key] < 0.0)
        if len(negative):
            k = int(negative[0])
            hint = " (a magnitude: the Robotics Toolbox writes Tc⁻ negative)" if key == "coulomb_negative" else ""
            raise ModelError(f"{prefix}{key} must be ≥ 0, got {values[key][k]:g} for {joint(k)}{hint}")
    return Drives(**values)


__all__ = ["Drives", "checked_drives"]
