"""JointState in, τ and its terms out: the message side of the node, shared with the bag tools.

One input message goes through `FeedforwardPipeline.evaluate` (validation, name matching, acceleration source, the
model, effort-limit clamping) to an `Evaluation` of plain arrays, or to a `Rejection` that says why not; the node
hands it the message's CDR bytes instead (`evaluate_serialized`: the same checks, no message object built).
`build_outputs` (OutputBuilder) turns an Evaluation into the node's output messages; the node publishes the same
messages pre-serialized (serialized.SerializedOutputs, whose templates are these messages serialized by rclpy).
The node and the offline bag tools call exactly these, so a bag processed offline gives the same messages as the
live node.

Input messages are read by duck typing (`.name`, `.position`, `.velocity`, `.effort`, `.header.stamp.sec/.nanosec`,
`.header.frame_id`), so rclpy messages and rosbags' deserialised messages both work. Outputs are rclpy messages.

Conventions (the README repeats them):
- names are matched, not positions: any order, extra joints ignored, every model joint required, no duplicates;
- acceleration source `message`: the JointState's `effort` array carries q̈ (a desired state's convention);
  `differentiate`: q̈ from successive velocities and header stamps, low-pass filtered; `zero`: q̈ = 0;
- outputs are in the `joints` order; `effort_commands` and `~/torques` carry the commanded τ (clamped to the effort
  limits when clamping is on); the term topics carry the unclamped terms, so that they still add up to the model's τ.
"""

from __future__ import annotations

import array
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from numpy.typing import NDArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension, MultiArrayLayout

from robot_dynamics.model import RobotModel, Terms
from robot_dynamics.ros.jointstate_cdr import CdrError, CdrNotRead, JointStateReader, JointStateValues

Vector = NDArray[np.float64]

# Topic names relative to the node (`~/x` is private: /<namespace>/<node name>/x).
EFFORT_COMMANDS_TOPIC = "effort_commands"
JOINT_STATES_TOPIC = "joint_states"
ROBOT_DESCRIPTION_TOPIC = "robot_description"
TORQUES_TOPIC = "~/torques"
MASS_MATRIX_TOPIC = "~/mass_matrix"
TERM_NAMES = ("inertia", "coriolis", "gravity", "friction", "external")
TERM_TOPICS = {name: f"~/{name}" for name in TERM_NAMES}
ALWAYS_PUBLISHED_TERMS = ("inertia", "coriolis", "gravity")  # friction and external only when configured

_NS = 1_000_000_000


class AccelerationSource(str, Enum):
    """Where q̈ comes from."""

    MESSAGE = "message"  # the JointState's effort array carries q̈ (desired states)
    DIFFERENTIATE = "differentiate"  # from successive velocities and header stamps, low-pass filtered (measured states)
    ZERO = "zero"


class Reason(str, Enum):
    """Why an input message was dropped. The values are the keys counted in /diagnostics."""

    EMPTY = "empty"
    WRONG_LENGTH = "wrong_length"
    NON_FINITE = "non_finite"
    MISSING_JOINT = "missing_joint"
    DUPLICATE_NAME = "duplicate_name"
    STAMP_BACKWARDS = "stamp_backwards"
    TOO_OLD = "too_old"
    NON_FINITE_RESULT = "non_finite_result"
    UNDECODABLE = "undecodable"  # bytes that are not a JointState (a raw publisher's, or a bag's)
    INTERNAL_ERROR = "internal_error"


@dataclass(frozen=True)
class Rejection:
    """A dropped message: the reason (for counting) and a detail for the warning."""

    reason: Reason
    detail: str

    def __str__(self) -> str:
        return f"{self.reason.value}: {self.detail}"


# ---------------------------------------------------------------------------------------------- stamps
def stamp_to_ns(stamp: Any) -> int:
    """builtin_interfaces/Time (or anything with .sec and .nanosec) → integer nanoseconds."""
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def ns_to_time(ns: int) -> Time:
    """Integer nanoseconds → builtin_interfaces/Time."""
    sec, nanosec = divmod(int(ns), _NS)
    return Time(sec=sec, nanosec=nanosec)


# ---------------------------------------------------------------------------------------------- names
class JointMatcher:
    """Finds the model's joints in a message's name list; the result for a name list is cached.

    Publishers send the same name list in every message, so the lookup (and its checks for duplicates and missing
    joints) runs once per distinct list, not once per message.
    """

    _CACHE_SIZE = 16

    def __init__(self, model_joints: Sequence[str]) -> None:
        self.model_joints = tuple(model_joints)
        self._cache: dict[tuple[str, ...], NDArray[np.intp] | Rejection] = {}

    def indices(self, names: Sequence[str]) -> NDArray[np.intp] | Rejection:
        """For each model joint, its index in `names`; or why that is impossible."""
        key = tuple(names)
        found = self._cache.get(key)
        if found is None:
            found = self._match(key)
            if len(self._cache) >= self._CACHE_SIZE:
                self._cache.clear()
            self._cache[key] = found
        return found

    def _match(self, names: tuple[str, ...]) -> NDArray[np.intp] | Rejection:
        where: dict[str, int] = {}
        duplicates = []
        for i, name in enumerate(names):
            if name in where:
                duplicates.append(name)
            where[name] = i
        if duplicates:
            return Rejection(Reason.DUPLICATE_NAME, f"joint name(s) {_quoted(sorted(set(duplicates)))} appear more than once")
        missing = [j for j in self.model_joints if j not in where]
        if missing:
            return Rejection(
                Reason.MISSING_JOINT,
                f"model joint(s) {_quoted(missing)} not in the message (it has {_quoted(names, limit=8)})",
            )
        return np.array([where[j] for j in self.model_joints], dtype=np.intp)


def output_order(model_joints: Sequence[str], joints: Sequence[str]) -> NDArray[np.intp]:
    """Index of each output joint in the model's order; `joints` must name every model joint exactly once.

    Raises ValueError with the unknown, missing or repeated names.
    """
    if not joints:
        return np.arange(len(model_joints), dtype=np.intp)
    known = {name: k for k, name in enumerate(model_joints)}
    unknown = [j for j in joints if j not in known]
    missing = [j for j in model_joints if j not in joints]
    repeated = sorted({j for j in joints if list(joints).count(j) > 1})
    problems = []
    if unknown:
        problems.append(f"unknown joint(s) {_quoted(unknown)}")
    if missing:
        problems.append(f"missing model joint(s) {_quoted(missing)}")
    if repeated:
        problems.append(f"repeated joint(s) {_quoted(repeated)}")
    if problems:
        raise ValueError(f"joints must list every model joint once ({_quoted(model_joints)}): {'; '.join(problems)}")
    return np.array([known[j] for j in joints], dtype=np.intp)


# ---------------------------------------------------------------------------------------------- reading a JointState
@dataclass(frozen=True)
class JointInput:
    """One JointState reduced to the model's joints, in the model's order. `qdd` is None unless read from effort."""

    stamp_ns: int
    frame_id: str
    q: Vector
    qd: Vector
    qdd: Vector | None


def read_joint_state(msg: Any, matcher: JointMatcher, *, effort_is_acceleration: bool) -> JointInput | Rejection:
    """Validate a JointState and pick the model's joints out of it.

    position and velocity must have one value per name (effort too when it carries q̈); only the model's joints
    are checked for NaN/Inf, since the extra joints are ignored anyway.
    """
    header = msg.header
    return _read_fields(
        msg.name, msg.position, msg.velocity, msg.effort, stamp_to_ns(header.stamp), str(header.frame_id), matcher,
        effort_is_acceleration,
    )


def read_joint_values(values: JointStateValues, matcher: JointMatcher, *, effort_is_acceleration: bool) -> JointInput | Rejection:
    """`read_joint_state` for a JointState decoded from CDR (jointstate_cdr.JointStateReader): the same checks."""
    return _read_fields(
        values.names, values.position, values.velocity, values.effort, values.stamp_ns, values.frame_id, matcher,
        effort_is_acceleration,
    )


def _read_fields(
    names: Sequence[str], position: Any, velocity: Any, effort: Any, stamp_ns: int, frame_id: str, matcher: JointMatcher,
    effort_is_acceleration: bool,
) -> JointInput | Rejection:
    n = len(names)
    if n == 0:
        return Rejection(Reason.EMPTY, "no joint names" + ("" if len(position) == 0 else f" but {len(position)} positions"))
    arrays = {"position": position, "velocity": velocity}
    if effort_is_acceleration:
        arrays["effort"] = effort
    for field_name, values in arrays.items():
        if len(values) != n:
            hint = (
                " (acceleration_source 'message' reads q̈ from effort; use 'differentiate' or 'zero' for measured states)"
                if field_name == "effort"
                else ""
            )
            return Rejection(Reason.WRONG_LENGTH, f"{field_name} has {len(values)} values for {n} names{hint}")
    idx = matcher.indices(names)
    if isinstance(idx, Rejection):
        return idx
    q = _floats(position)[idx]
    qd = _floats(velocity)[idx]
    qdd = _floats(effort)[idx] if effort_is_acceleration else None
    # One sum is finite only if every value is (NaN and Inf propagate): the common case costs one check, not three.
    # A finite sum of huge values can still overflow, so a non-finite sum only means "look closer".
    total = q.sum() + qd.sum() + (qdd.sum() if qdd is not None else 0.0)
    if not math.isfinite(total):
        for field_name, values in (("position", q), ("velocity", qd), ("effort (q̈)", qdd)):
            if values is not None and not np.isfinite(values).all():
                bad = [matcher.model_joints[k] for k in np.flatnonzero(~np.isfinite(values))]
                return Rejection(Reason.NON_FINITE, f"{field_name} of {_quoted(bad)} is NaN or Inf")
    return JointInput(stamp_ns, frame_id, q, qd, qdd)


def _floats(values: Any) -> Vector:
    """A float64 view of an rclpy array('d') (no copy), or any sequence as a float array (rosbags gives numpy)."""
    if isinstance(values, array.array) and values.typecode == "d":
        return np.frombuffer(values, dtype=np.float64) if len(values) else np.zeros(0)
    return np.asarray(values, dtype=np.float64)


def check_age(stamp_ns: int, now_ns: int, max_age: float) -> Rejection | None:
    """A message older than max_age seconds (0 = no limit) by the node's clock (sim time when use_sim_time)."""
    if max_age <= 0.0:
        return None
    age = (now_ns - stamp_ns) / _NS
    if age > max_age:
        return Rejection(Reason.TOO_OLD, f"stamp is {age:.3f} s old, more than max_input_age = {max_age:g} s")
    return None


class VelocityDifferentiator:
    """q̈ from successive q̇ and header stamps, through a first-order low-pass filter with cut-off `cutoff_hz`.

    Message stamps, not the clock, give Δt, so replayed bags and sim time give the same q̈ as live data. The filter
    is y += α (x − y), α = Δt / (Δt + 1/(2π f_c)): the discrete form of a first-order lag that stays correct when
    Δt varies. The first message after a reset has no predecessor: q̈ = 0 for it (the feedforward keeps flowing).
    A stamp that is not after the previous one is rejected, and becomes the new reference: after a jump back in
    time (a simulation reset, a bag replayed in a loop) the next message is differentiated against it instead of
    every later message being rejected.
    """

    def __init__(self, cutoff_hz: float) -> None:
        if not cutoff_hz > 0.0:
            raise ValueError(f"the cut-off frequency must be > 0 Hz, got {cutoff_hz:g}")
        self._time_constant = 1.0 / (2.0 * math.pi * cutoff_hz)
        self.cutoff_hz = cutoff_hz
        self.reset()

    def reset(self) -> None:
        self._stamp_ns: int | None = None
        self._qd: Vector | None = None
        self._qdd: Vector | None = None

    def update(self, stamp_ns: int, qd: Vector) -> Vector | Rejection:
        """The filtered q̈ at this message, or a Rejection when its stamp is not after the previous one."""
        if self._stamp_ns is None or self._qd is None or self._qdd is None or len(self._qd) != len(qd):
            self._stamp_ns, self._qd, self._qdd = stamp_ns, qd.copy(), np.zeros_like(qd)
            return self._qdd.copy()
        dt = (stamp_ns - self._stamp_ns) / _NS
        if dt <= 0.0:
            self._stamp_ns, self._qd = stamp_ns, qd.copy()
            return Rejection(Reason.STAMP_BACKWARDS, f"stamp is {-dt:.6f} s before the previous message's (differentiating q̇ needs increasing stamps)")
        raw = (qd - self._qd) / dt
        alpha = dt / (dt + self._time_constant)
        self._qdd = self._qdd + alpha * (raw - self._qdd)
        self._stamp_ns, self._qd = stamp_ns, qd.copy()
        return self._qdd.copy()


# ---------------------------------------------------------------------------------------------- the pipeline
@dataclass(frozen=True)
class PipelineSettings:
    """The per-message behaviour that runtime parameters change."""

    acceleration_source: AccelerationSource = AccelerationSource.MESSAGE
    cutoff_hz: float = 50.0
    clamp_to_effort_limits: bool = True
    max_input_age: float = 0.0  # s; 0 = no limit


@dataclass(frozen=True)
class Evaluation:
    """Everything the outputs of one input message need, as arrays in the output (`joints`) order."""

    stamp_ns: int
    frame_id: str
    position: Vector
    velocity: Vector
    acceleration: Vector
    command: Vector  # τ as commanded: the total, clamped to the effort limits when clamping is on
    terms: Terms  # unclamped, output order
    clamped: NDArray[np.bool_]  # which joints the clamp changed
    q_model: Vector  # q in the model's order (for the mass matrix)
    friction_active: bool
    external_active: bool

    @property
    def published_terms(self) -> tuple[str, ...]:
        """The term topics this evaluation goes to: inertia, coriolis, gravity; friction and external if configured."""
        extra = (("friction",) if self.friction_active else ()) + (("external",) if self.external_active else ())
        return ALWAYS_PUBLISHED_TERMS + extra


class FeedforwardPipeline:
    """One JointState → Evaluation | Rejection, for one model, output order and settings.

    Holds the only state between messages (the differentiator). The node swaps `model` and `settings` when
    parameters change; a swap takes effect on the next message.
    """

    def __init__(self, model: RobotModel, joints: Sequence[str] = (), settings: PipelineSettings | None = None) -> None:
        self.matcher = JointMatcher(model.joint_names)
        self.out = output_order(model.joint_names, joints)
        self._reorder = not np.array_equal(self.out, np.arange(model.dof))
        self.joint_names = [model.joint_names[k] for k in self.out]
        self._settings = settings or PipelineSettings()
        self._differentiator = VelocityDifferentiator(self._settings.cutoff_hz)
        self._reader = JointStateReader()
        self._model = model
        self._adopt(model)

    @property
    def model(self) -> RobotModel:
        """The model; replace it (same joints) to change gravity, payload, friction or wrench. Do not mutate it."""
        return self._model

    @model.setter
    def model(self, model: RobotModel) -> None:
        if model.joint_names != self._model.joint_names:
            raise ValueError("a replacement model must have the same joints")
        self._model = model
        self._adopt(model)

    def _adopt(self, model: RobotModel) -> None:
        """What the 1 kHz path would otherwise recompute for every message (np.any on tiny arrays is not free)."""
        self._limits = model.effort_limits[self.out]
        self._lower = -self._limits
        self._has_limits = bool(np.isfinite(self._limits).any())
        self._friction_active = model.friction.active
        self._external_active = model.wrench.active

    @property
    def settings(self) -> PipelineSettings:
        return self._settings

    @settings.setter
    def settings(self, settings: PipelineSettings) -> None:
        old = self._settings
        self._settings = settings
        if settings.cutoff_hz != old.cutoff_hz or settings.acceleration_source != old.acceleration_source:
            # A new filter or a new source: the old filter state describes a different signal.
            self._differentiator = VelocityDifferentiator(settings.cutoff_hz)

    def evaluate(self, msg: Any, now_ns: int | None = None) -> Evaluation | Rejection:
        """Validate, match, find q̈, compute every term; `now_ns` (the node's clock) is needed for max_input_age."""
        state = read_joint_state(msg, self.matcher, effort_is_acceleration=self._settings.acceleration_source == AccelerationSource.MESSAGE)
        return self._evaluate_state(state, now_ns)

    def evaluate_serialized(self, raw: bytes, now_ns: int | None = None) -> Evaluation | Rejection:
        """`evaluate` for a serialized JointState (a raw subscription's bytes), decoded without a message object.

        Bytes the fast reader does not take but that may be a JointState (big-endian or XCDR2 CDR, names that are not
        UTF-8) go through rclpy's own deserializer; bytes that are no JointState are rejected as undecodable, with
        the reader's reason (rclpy's would only add a line on stderr per message).
        """
        try:
            values = self._reader.read(raw)
        except CdrNotRead:
            return self._evaluate_undecoded(raw, now_ns)
        except CdrError as exc:
            return _undecodable(raw, str(exc))
        state = read_joint_values(values, self.matcher, effort_is_acceleration=self._settings.acceleration_source == AccelerationSource.MESSAGE)
        return self._evaluate_state(state, now_ns)

    def _evaluate_undecoded(self, raw: bytes, now_ns: int | None) -> Evaluation | Rejection:
        from rclpy.serialization import deserialize_message  # here: the bag tools use this module without rclpy

        try:
            msg = deserialize_message(raw, JointState)
        except Exception as exc:  # noqa: BLE001 — whatever rclpy raises for bytes that are not a JointState
            return _undecodable(raw, rcl_message(str(exc)) or type(exc).__name__)
        return self.evaluate(msg, now_ns)

    def _evaluate_state(self, state: JointInput | Rejection, now_ns: int | None) -> Evaluation | Rejection:
        if isinstance(state, Rejection):
            return state
        s = self._settings
        source = s.acceleration_source
        if now_ns is not None:
            too_old = check_age(state.stamp_ns, now_ns, s.max_input_age)
            if too_old is not None:
                return too_old
        if source == AccelerationSource.MESSAGE:
            qdd = state.qdd
        elif source == AccelerationSource.DIFFERENTIATE:
            qdd = self._differentiator.update(state.stamp_ns, state.qd)
            if isinstance(qdd, Rejection):
                return qdd
        else:
            qdd = np.zeros_like(state.q)
        assert qdd is not None
        return self.evaluate_arrays(state, qdd)

    def evaluate_arrays(self, state: JointInput, qdd: Vector) -> Evaluation | Rejection:
        """The model's terms for a validated state (model order) and its q̈, reordered and clamped."""
        terms = model_terms(self._model, state.q, state.qd, qdd)
        total = terms.total
        if not math.isfinite(total.sum()) and not np.isfinite(total).all():
            # Finite inputs can still overflow (q̇ = 1e200): never put a non-finite number on the wire.
            return Rejection(Reason.NON_FINITE_RESULT, "the model's τ is not finite for this state (overflow?)")
        q, qd = state.q, state.qd
        if self._reorder:
            o = self.out
            total, q, qd, qdd = total[o], q[o], qd[o], qdd[o]
            # the reordered total rides along: adding the five terms again would cost the hot path for nothing
            terms = Terms(terms.inertia[o], terms.coriolis[o], terms.gravity[o], terms.friction[o], terms.external[o], total)
        if self._settings.clamp_to_effort_limits and self._has_limits:
            command = np.minimum(np.maximum(total, self._lower), self._limits)  # np.clip, at a third of its overhead
            clamped = command != total
        else:
            command, clamped = total, np.zeros(len(total), dtype=bool)
        return Evaluation(
            stamp_ns=state.stamp_ns,
            frame_id=state.frame_id,
            position=q,
            velocity=qd,
            acceleration=qdd,
            command=command,
            terms=terms,
            clamped=clamped,
            q_model=state.q,
            friction_active=self._friction_active,
            external_active=self._external_active,
        )

    def mass_matrix(self, evaluation: Evaluation) -> NDArray[np.float64]:
        """D(q) at the evaluation's configuration, rows and columns in the output order."""
        D = self._model.mass_matrix(evaluation.q_model)
        return D[np.ix_(self.out, self.out)] if self._reorder else D


def model_terms(model: RobotModel, q: Vector, qd: Vector, qdd: Vector) -> Terms:
    """Every term for one validated state (or a batch): RobotModel.inverse_dynamics, the core's own call.

    The node and the bag tools both come through here, so their numbers are the core's bit for bit (the compiled
    kernel gives a batch's rows exactly its single-state results).
    """
    return model.inverse_dynamics(q, qd, qdd)


# ---------------------------------------------------------------------------------------------- output messages
@dataclass
class OutputMessages:
    """The node's messages for one input. `terms` maps a term name to its JointState; keys follow TERM_TOPICS."""

    effort_commands: Float64MultiArray
    torques: JointState
    terms: dict[str, JointState] = field(default_factory=dict)
    mass_matrix: Float64MultiArray | None = None  # 2-D layout

    def by_topic(self) -> dict[str, Any]:
        """Topic (relative to the node, as the node names them) → message."""
        out = {EFFORT_COMMANDS_TOPIC: self.effort_commands, TORQUES_TOPIC: self.torques}
        out.update({TERM_TOPICS[name]: msg for name, msg in self.terms.items()})
        if self.mass_matrix is not None:
            out[MASS_MATRIX_TOPIC] = self.mass_matrix
        return out


def float_array(values: Vector) -> array.array:
    """numpy → array('d'): rclpy's fast path for float64[] fields (a list is checked element by element)."""
    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


def effort_commands_message(evaluation: Evaluation) -> Float64MultiArray:
    """std_msgs/Float64MultiArray of the commanded τ in `joints` order, as a forward-command controller expects."""
    msg = Float64MultiArray()
    msg.data = float_array(evaluation.command)
    return msg


def mass_matrix_message(D: NDArray[np.float64]) -> Float64MultiArray:
    """std_msgs/Float64MultiArray with a 2-D row-major layout: dim[0] rows (stride n·n), dim[1] columns (stride n)."""
    n = D.shape[0]
    layout = MultiArrayLayout(
        dim=[MultiArrayDimension(label="rows", size=n, stride=n * n), MultiArrayDimension(label="cols", size=n, stride=n)],
        data_offset=0,
    )
    return Float64MultiArray(layout=layout, data=float_array(D.reshape(-1)))


class OutputBuilder:
    """Evaluation → the node's output messages (new message objects on every call).

    The node itself publishes the same content as bytes (robot_dynamics.ros.serialized, templates serialized from
    these very messages); the bag tools build the messages here.
    """

    def __init__(self, joint_names: Sequence[str]) -> None:
        self.joint_names = list(joint_names)

    def effort_commands(self, evaluation: Evaluation) -> Float64MultiArray:
        return effort_commands_message(evaluation)

    def joint_state(self, evaluation: Evaluation, effort: Vector, with_state: bool = False) -> JointState:
        """A JointState stamped and framed like the input, names in `joints` order, effort (and q, q̇ if asked)."""
        msg = JointState()
        msg.name = self.joint_names
        stamp = msg.header.stamp
        stamp.sec, stamp.nanosec = divmod(evaluation.stamp_ns, _NS)
        msg.header.frame_id = evaluation.frame_id
        if with_state:
            msg.position = float_array(evaluation.position)
            msg.velocity = float_array(evaluation.velocity)
        msg.effort = float_array(effort)
        return msg

    def build(self, evaluation: Evaluation, mass_matrix: NDArray[np.float64] | None = None) -> OutputMessages:
        """Every output message of one evaluation, as the node publishes them."""
        ev = evaluation
        return OutputMessages(
            effort_commands=self.effort_commands(ev),
            torques=self.joint_state(ev, ev.command, with_state=True),
            terms={name: self.joint_state(ev, getattr(ev.terms, name)) for name in ev.published_terms},
            mass_matrix=None if mass_matrix is None else mass_matrix_message(mass_matrix),
        )


def build_outputs(evaluation: Evaluation, joint_names: Sequence[str], mass_matrix: NDArray[np.float64] | None = None) -> OutputMessages:
    """Every output message of one evaluation, exactly as the node publishes them."""
    return OutputBuilder(joint_names).build(evaluation, mass_matrix)


# ---------------------------------------------------------------------------------------------- arrays → JointState
def joint_state_from_arrays(
    names: Sequence[str],
    position: Sequence[float] | Vector,
    velocity: Sequence[float] | Vector,
    effort: Sequence[float] | Vector = (),
    stamp_ns: int = 0,
    frame_id: str = "",
) -> JointState:
    """A sensor_msgs/JointState, e.g. a desired state with effort = q̈ (acceleration_source 'message')."""
    msg = JointState()
    msg.header = Header(stamp=ns_to_time(stamp_ns), frame_id=frame_id)
    msg.name = list(names)
    msg.position = float_array(np.asarray(position, dtype=float))
    msg.velocity = float_array(np.asarray(velocity, dtype=float))
    msg.effort = float_array(np.asarray(effort, dtype=float))
    return msg


def joint_state_arrays(msg: Any, names: Sequence[str]) -> tuple[Vector, Vector, Vector]:
    """(position, velocity, effort) of the named joints, in that order; empty fields give empty arrays.

    Raises ValueError naming a missing joint or a wrong-length field: for reading outputs back (tests, bag tools).
    """
    where = {name: i for i, name in enumerate(msg.name)}
    missing = [n for n in names if n not in where]
    if missing:
        raise ValueError(f"joint(s) {_quoted(missing)} not in the message")
    idx = np.array([where[n] for n in names], dtype=np.intp)
    out = []
    for field_name in ("position", "velocity", "effort"):
        values = np.asarray(getattr(msg, field_name), dtype=float)
        if len(values) == 0:
            out.append(np.zeros(0))
        elif len(values) != len(msg.name):
            raise ValueError(f"{field_name} has {len(values)} values for {len(msg.name)} names")
        else:
            out.append(values[idx])
    return out[0], out[1], out[2]


def _undecodable(raw: bytes, why: str) -> Rejection:
    return Rejection(Reason.UNDECODABLE, f"{len(raw)} bytes that are not a sensor_msgs/JointState in CDR ({why})")


def rcl_message(text: str) -> str:
    """rcl's error text in one line, without its ', at src/file.c:123' trail of C and C++ source locations."""
    return re.sub(r",? at \S+\.(?:c|cc|cpp):\d+", "", " ".join(text.split()))


def _quoted(names: Sequence[str], limit: int = 12) -> str:
    shown = ", ".join(f"'{n}'" for n in list(names)[:limit])
    return shown + (f", … ({len(names)} in all)" if len(names) > limit else "")
