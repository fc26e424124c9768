"""robot_dynamics: feedforward joint torques from the Lagrange–Euler model, term by term.

    >>> import robot_dynamics
    >>> arm = robot_dynamics.load_model("config/two_link_arm.yaml")
    >>> terms = arm.inverse_dynamics(q, qd, qdd)      # terms.inertia, .coriolis, .gravity, ..., .total
"""

from robot_dynamics.errors import ModelError, ModelWarning, StateError
from robot_dynamics.model import Branch, Drives, Friction, Joint, Mimic, RigidBody, RobotModel, Terms, Wrench
from robot_dynamics.sources import default_model_path, load_model

__all__ = [
    "Branch",
    "Drives",
    "Friction",
    "Joint",
    "Mimic",
    "ModelError",
    "ModelWarning",
    "RigidBody",
    "RobotModel",
    "StateError",
    "Terms",
    "Wrench",
    "default_model_path",
    "load_model",
]
__version__ = "0.1.0"
