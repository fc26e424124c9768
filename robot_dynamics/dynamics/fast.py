"""The lecture's Lagrange–Euler terms with the sums reordered: O(n) per sample, compiled with numba.

These are the same D(q) q̈, h(q, q̇) and C(q) as `explicit.py` (docs/model.md#reordered-sums):

    Δ_k = M_k Q_k M_k⁻¹                      joint k's generator in the base frame, a twist (ω_k, v_k)
    P_j = T_j J_j T_jᵀ                       link j's pseudo-inertia in the base frame
    W_j = Σ_{k≤j} Δ_k q̇_k                    Ṫ_j = W_j T_j
    V_j = Σ_{k≤j} [W_{k−1}, Δ_k] q̇_k + W_j²  Σ_{c,d} U_jcd q̇_c q̇_d = V_j T_j
    A_j = Σ_{k≤j} Δ_k q̈_k                    Σ_c U_jc q̈_c = A_j T_j
    h_i = ⟨Σ_{j≥i} V_j P_j, Δ_i⟩,   (D q̈)_i = ⟨Σ_{j≥i} A_j P_j, Δ_i⟩
    C_i = −ḡ Δ_i Σ_{j≥i} m_j T_j r̄_j
    D_ic = ⟨Δ_c Σ_{j≥max(i,c)} P_j, Δ_i⟩

Structure used for speed (none of it changes the numbers beyond rounding):
- Every Δ and X ∈ {V_j, A_j} has a zero last row, so only the top 3x4 block of X P_j enters ⟨X P_j, Δ⟩, and only
  six numbers of it: ⟨F, Δ⟩ = n·ω + f·v with n = axial(F[:3, :3]), f = F[:3, 3]. The backward sums are therefore
  sums of these 6-vectors ("wrenches"), and the Frobenius product is a 6-term dot product.
- The chain is turned into tables once (tables.py): axes onto z, fixed transforms merged, bodies in joint frames.
- Poses are 3x4 affine blocks held in registers as 12-tuples (row-major); vectors are 3-tuples. The larger helpers
  are `inline="always"`: left to LLVM they stay calls that pass tuples through memory.
- One forward pass (kernels/forward.py), in the mode its kernel needs, fills a per-joint scratch table that the
  backward passes of the terms, the mass matrix, the Jacobian and the tip pose read; the terms' backward pass adds
  τ_f, Jᵀw and τ as it goes. The scratch belongs to the `Kernel`, allocated with it; a call allocates only its output.
- The kernels check the states themselves (shapes agree, values finite; StateError otherwise): they do no bounds
  checks, and the check is far cheaper there than in numpy.
- A model with mimic joints or moving branches is a tree: `TreeKernel` holds it as paths, each a chain through the
  same passes, gathered from and projected back onto the independent joints in the same compiled call
  (docs/model.md#mimic-joints). A plain chain never takes that route.

The functions here take C-contiguous float64 arrays (RobotModel's checks make them so); the terms' entry points
raise TypeError for anything else, and RobotModel then converts and calls again. `cache=True` keeps the machine
code on disk for later processes. Importing this module imports no compiled code and not numba: each kernel module
is imported at the first use of one of its kernels (the terms' one-thread kernel then loads, compiled for its two
argument layouts only; every other kernel loads at its first call), after the cache is cleared if any of their
sources changed since it was filled (kernels/cache.py). A process that chose the kernels compiled ahead of time
(kernels/ahead.py; the node does) calls those for one state and never imports numba unless it needs another kernel.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.chain import Chain
from robot_dynamics.dynamics import kernels
from robot_dynamics.dynamics.kernels import PLAIN_ROWS, ROWS, WORK_COLUMNS, ahead, packed_size
from robot_dynamics.dynamics.tables import chain_tables, tree_tables
from robot_dynamics.errors import ModelError, StateError
from robot_dynamics.states import ready1, ready3

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]

NOT_READY = "q, qd and qdd must be C-contiguous float64 arrays of shape (n,) or (N, n)"

# Below this many samples the thread pool's start-up costs more than the second core gives back.
_PARALLEL_MIN_SAMPLES = 64


def _pool_size() -> int:
    """numba's NUMBA_NUM_THREADS, found as numba finds it (the environment, else the CPUs this process may use),
    without importing numba: the node's process does not."""
    configured = os.environ.get("NUMBA_NUM_THREADS", "").strip()
    if configured.isdigit() and int(configured) > 0:
        return int(configured)
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


# A parallel batch goes in up to 4 chunks per thread (see _chunks), each with its own scratch table.
_MAX_CHUNKS = 4 * _pool_size()


@dataclass(frozen=True, slots=True)
class Kernel:
    """A chain ready for the compiled kernels: its tables and the scratch they work in (built once, then reused).

    packed: the chain table links (n, 27), the loads (23 + 7n,) as kernels/layout.py lays them out, and the scratch
    work (n, 22) of a single state or a one-thread batch, in one buffer (layout.packed_size), as the kernels take
    them; chunk_work (chunks, n, 22): the scratch of each piece of a parallel batch. Only the scratch is ever written.
    rows: the output block's rows, kernels.block_rows of the loads (PLAIN_ROWS for a chain without friction, wrench
    and drives, ROWS otherwise).
    """

    packed: Vector
    chunk_work: Matrix
    dof: int
    rows: int

    def __post_init__(self) -> None:
        n = self.dof
        for name, a, shape in (
            ("packed", self.packed, (packed_size(n),)),
            ("chunk_work", self.chunk_work, (_MAX_CHUNKS, n, WORK_COLUMNS)),
        ):
            if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous and a.shape == shape):
                raise ModelError(f"Kernel.{name} must be a C-contiguous float64 array of shape {shape}")
        if self.packed[0] != n:
            raise ModelError(f"Kernel.packed must start with the number of joints, {n}")
        compiled = kernels.one_state()
        rows = compiled.block_rows(compiled.unpack(self.packed)[1], n)
        if self.rows != rows:
            raise ModelError(f"Kernel.rows must be {rows} for these loads")

    @classmethod
    def of(
        cls, chain: Chain, friction: Matrix | None = None, wrench: Vector | None = None, drives: Matrix | None = None
    ) -> Kernel:
        """The kernel of a chain with its loads (see tables.chain_tables), with fresh scratch."""
        links, loads = chain_tables(chain, friction, wrench, drives)
        n = chain.dof
        packed = np.zeros(packed_size(n))
        packed[0] = n
        compiled = kernels.one_state()
        table, packed_loads, _ = compiled.unpack(packed)  # views: filled in place
        table[:], packed_loads[:] = links, loads
        return cls(packed, np.zeros((_MAX_CHUNKS, n, WORK_COLUMNS)), n, compiled.block_rows(loads, n))

    def block(self, *samples: int) -> Matrix:
        """A new output block (rows, *samples, n): uninitialised for a plain chain, whose kernel writes all of it;
        zero-filled otherwise, so that the kernels need not write the rows of loads the chain does not have."""
        shape = (self.rows, *samples, self.dof)
        return np.empty(shape) if self.rows == PLAIN_ROWS else np.zeros(shape)


@dataclass(frozen=True, slots=True)
class TreeKernel:
    """A tree (mimic joints, moving branches) ready for the compiled kernels: its paths' tables (tables.TreeTables)
    and the scratch they work in, a copy per chunk of a parallel batch (index 0 for one state or one thread).

    work (chunks, R, 22), states (chunks, 3, R) the full q, q̇, q̈ of the R path rows, partial (chunks, 7, R) their
    terms before the projection, block (n_max, n_max) a path's mass matrix, jacobian (6, n_0) path 0's.
    """

    links: Matrix
    bounds: NDArray[np.int64]
    path_loads: Vector
    coordinates: Matrix
    loads: Vector
    work: Matrix
    states: Matrix
    partial: Matrix
    block: Matrix
    jacobian: Matrix
    dof: int

    @classmethod
    def of(
        cls,
        paths: list[Chain],
        coordinates: list[Matrix],
        dof: int,
        friction: Matrix | None = None,
        wrench: Vector | None = None,
        drives: Matrix | None = None,
    ) -> TreeKernel:
        """The kernel of a tree given as paths and their coordinate maps (see tables.tree_tables)."""
        t = tree_tables(paths, coordinates, dof, friction, wrench, drives)
        R, widest = t.links.shape[0], max(chain.dof for chain in paths)
        return cls(
            t.links,
            t.bounds,
            t.path_loads,
            t.coordinates,
            t.loads,
            np.zeros((_MAX_CHUNKS, R, WORK_COLUMNS)),
            np.zeros((_MAX_CHUNKS, 3, R)),
            np.zeros((_MAX_CHUNKS, ROWS, R)),
            np.zeros((widest, widest)),
            np.zeros((6, paths[0].dof)),
            dof,
        )

    def tables(self) -> tuple[Matrix, NDArray[np.int64], Vector, Matrix, Vector]:
        return self.links, self.bounds, self.path_loads, self.coordinates, self.loads


def inverse_dynamics(kernel: Kernel, q: Vector, qd: Vector, qdd: Vector, out: Matrix | None = None) -> Matrix:
    """Rows (D q̈, h, C, τ_f, Jᵀw, τ_drive, τ) in one compiled pass, τ their sum: (7, n) for one state, (7, N, n);
    a plain chain's (kernel.rows = 4) rows are (D q̈, h, C, τ), the other three being exactly 0.

    `out`, if given, is filled and returned (a C-contiguous float64 array of that shape); else a new block.
    """
    if out is None:
        return terms_call(kernel)(q, qd, qdd)
    return _terms_into(kernel, q, qd, qdd, _check_out(out))


def terms_call(kernel: Kernel) -> Callable[[Vector, Vector, Vector], Matrix]:
    """inverse_dynamics(kernel, q, qd, qdd) as a function of the states alone, what RobotModel calls: one state or a
    small batch goes to the one-thread kernel in one call, its block allocated here and not zeroed (the kernel then
    writes every row, which for so few samples costs less than zeroing); a larger batch to the general path."""
    compiled = ahead.chosen()
    if compiled is not None:
        return _ahead_terms_call(kernel, compiled)
    run, packed, rows, n = kernels.inverse_dynamics, kernel.packed, kernel.rows, kernel.dof
    single = (rows, n)

    def terms(q: Vector, qd: Vector, qdd: Vector) -> Matrix:
        ndim = getattr(q, "ndim", 0)
        if ndim == 1:
            out = np.empty(single)
        elif ndim == 2 and len(q) < _PARALLEL_MIN_SAMPLES:
            out = np.empty((rows, len(q), n))
        else:
            return _terms_into(kernel, q, qd, qdd, None)
        try:
            run(packed, q, qd, qdd, out, False)
        except TypeError:  # no compiled version for these argument types (the kernel is made for two)
            raise TypeError(NOT_READY) from None
        return out

    return terms


def _ahead_terms_call(kernel: Kernel, compiled: Any) -> Callable[[Vector, Vector, Vector], Matrix]:
    """terms_call with the kernels compiled ahead of time: the same calls, behind the type check the JIT's
    dispatcher makes (ready3; the compiled module makes none); a larger batch to the general path, the JIT's."""
    one, batch = compiled.inverse_dynamics, compiled.inverse_dynamics_batch
    packed, rows, n = kernel.packed, kernel.rows, kernel.dof

    def terms(q: Vector, qd: Vector, qdd: Vector) -> Matrix:
        if not ready3(q, qd, qdd):
            raise TypeError(NOT_READY)
        if q.ndim == 1:
            out = np.empty((rows, n))
            one(packed, q, qd, qdd, out, False)
        elif q.ndim == 2 and len(q) < _PARALLEL_MIN_SAMPLES:
            out = np.empty((rows, len(q), n))
            batch(packed, q, qd, qdd, out, False)
        else:
            return _terms_into(kernel, q, qd, qdd, None)
        return out

    return terms


def _terms_into(kernel: Kernel, q: Vector, qd: Vector, qdd: Vector, out: Matrix | None) -> Matrix:
    """The terms into `out`, or into a new block (zeroed where the chain's kernel leaves rows out), over the thread
    pool for a large batch."""
    zeroed = out is None
    if zeroed:  # for anything but (N, n) arrays of states, the kernel refuses the call below
        out = kernel.block(len(q))
    if out.ndim == 3 and out.shape[1] >= _PARALLEL_MIN_SAMPLES and _threads() > 1:
        if not ready3(q, qd, qdd):  # the parallel kernel compiles on demand: only for the layout it is made for
            raise TypeError(NOT_READY)
        with _chunk_by_chunk():
            kernels.inverse_dynamics_parallel(
                kernel.packed, kernel.chunk_work, q, qd, qdd, out, _chunks(q.shape[0]), zeroed
            )
        return out
    try:
        kernels.inverse_dynamics(kernel.packed, q, qd, qdd, out, zeroed)
    except TypeError:  # no compiled version for these argument types (the kernel is made for two)
        raise TypeError(NOT_READY) from None
    return out


def mass_matrix(kernel: Kernel, q: Vector, out: Matrix | None = None) -> Matrix:
    """D(q), (n, n) — or (N, n, n) for a batch (N, n) of configurations; `out`, if given, is filled and returned."""
    n = kernel.dof
    if q.ndim == 1:
        D = np.empty((n, n)) if out is None else _check_out(out)
        compiled = ahead.chosen()  # it does not check types: only for a q that is ready as it is
        (kernels if compiled is None or not ready1(q) else compiled).mass_matrix(kernel.packed, q, D)
    elif q.ndim == 2:
        D = np.empty((q.shape[0], n, n)) if out is None else _check_out(out)
        with _chunk_by_chunk():
            kernels.mass_matrix_batch(kernel.packed, kernel.chunk_work, q, D, _chunks(q.shape[0]))
    else:
        raise StateError(f"q must have shape (n,) or (N, n), got {q.shape}")
    return D


def tip_jacobian(kernel: Kernel, q: Vector, out: Matrix | None = None) -> Matrix:
    """The tip's geometric Jacobian in the base frame, rows (velocity of the tip origin; ω): (6, n) or (N, 6, n)."""
    J = np.empty(_shape(q, (6, kernel.dof))) if out is None else _check_out(out)
    kernels.tip_jacobian(kernel.packed, q, J)
    return J


def tip_pose(kernel: Kernel, q: Vector, out: Matrix | None = None) -> Matrix:
    """The tip frame's pose in the base frame, T_n · tip: (4, 4) or (N, 4, 4)."""
    T = np.empty(_shape(q, (4, 4))) if out is None else _check_out(out)
    kernels.tip_pose(kernel.packed, q, T)
    return T


# ---------------------------------------------------------------------------------------------- trees
def tree_inverse_dynamics(kernel: TreeKernel, q: Vector, qd: Vector, qdd: Vector, out: Matrix | None = None) -> Matrix:
    """`inverse_dynamics` for a tree: the same rows, of the independent joints, τ = Gᵀ τ_full."""
    k = kernel
    if not ready3(q, qd, qdd):
        raise TypeError(NOT_READY)
    if q.ndim == 1:
        out = np.zeros((ROWS, k.dof)) if out is None else _check_out(out)
        kernels.tree_inverse_dynamics(*k.tables(), k.work[0], k.states[0], k.partial[0], q, qd, qdd, out)
        return out
    if q.ndim != 2:
        raise StateError(f"q must have shape (n,) or (N, n), got {q.shape}")
    out = np.zeros((ROWS, q.shape[0], k.dof)) if out is None else _check_out(out)
    if q.shape[0] >= _PARALLEL_MIN_SAMPLES and _threads() > 1:
        with _chunk_by_chunk():
            kernels.tree_inverse_dynamics_parallel(
                *k.tables(), k.work, k.states, k.partial, q, qd, qdd, out, _chunks(q.shape[0])
            )
    else:
        kernels.tree_inverse_dynamics(*k.tables(), k.work[0], k.states[0], k.partial[0], q, qd, qdd, out)
    return out


def tree_mass_matrix(kernel: TreeKernel, q: Vector, out: Matrix | None = None) -> Matrix:
    """D(q) = Σ_paths G_pᵀ D_p G_p of the independent joints: (n, n), or (N, n, n) for a batch."""
    k = kernel
    D = np.empty(_shape(q, (k.dof, k.dof))) if out is None else _check_out(out)
    kernels.tree_mass_matrix(k.links, k.bounds, k.coordinates, k.loads, k.work[0], k.states[0], k.block, q, D)
    return D


def tree_tip_jacobian(kernel: TreeKernel, q: Vector, out: Matrix | None = None) -> Matrix:
    """The tip's geometric Jacobian with respect to the independent joints: (6, n) or (N, 6, n)."""
    k = kernel
    J = np.empty(_shape(q, (6, k.dof))) if out is None else _check_out(out)
    kernels.tree_tip_jacobian(*k.tables(), k.work[0], k.states[0], k.jacobian, q, J)
    return J


def tree_tip_pose(kernel: TreeKernel, q: Vector, out: Matrix | None = None) -> Matrix:
    """The tip frame's pose in the base frame: (4, 4) or (N, 4, 4)."""
    k = kernel
    T = np.empty(_shape(q, (4, 4))) if out is None else _check_out(out)
    kernels.tree_tip_pose(*k.tables(), k.work[0], k.states[0], q, T)
    return T


def _shape(q: Vector, each: tuple[int, int]) -> tuple[int, ...]:
    """The output's shape: `each` for one configuration (n,), (N, *each) for a batch (N, n)."""
    if q.ndim == 1:
        return each
    if q.ndim != 2:
        raise StateError(f"q must have shape (n,) or (N, n), got {q.shape}")
    return (q.shape[0], *each)


def _check_out(out: Matrix) -> Matrix:
    """A caller's output array, if the kernels can write it as it is (the kernels check its shape)."""
    if not (isinstance(out, np.ndarray) and out.dtype == np.float64 and out.flags.c_contiguous and out.flags.writeable):
        raise StateError("out must be a writeable C-contiguous float64 array")
    return out


def _chunks(samples: int) -> int:
    """A few contiguous chunks per thread, taken one by one, so a busy core does not hold the batch back; 1 if small."""
    if samples < _PARALLEL_MIN_SAMPLES:
        return 1
    return min(samples, 4 * _threads(), _MAX_CHUNKS)


def _threads() -> int:
    """The thread pool's size now. numba is imported here, by the first batch large enough for the pool."""
    from numba import get_num_threads

    return get_num_threads()


def _chunk_by_chunk() -> Any:
    """Hand a parallel loop's chunks out one by one: the machine's other core may be busy."""
    from numba import parallel_chunksize

    return parallel_chunksize(1)


__all__ = [
    "Kernel",
    "TreeKernel",
    "inverse_dynamics",
    "mass_matrix",
    "terms_call",
    "tip_jacobian",
    "tip_pose",
    "tree_inverse_dynamics",
    "tree_mass_matrix",
    "tree_tip_jacobian",
    "tree_tip_pose",
]
