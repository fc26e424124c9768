"""The layouts the kernels share: the columns of the chain table `links`, the loads vector, the forward pass's
modes, the scratch table `work` and the rows of the terms' output block (plain constants, no compiled code).

tables.py fills `links` and `loads` by these constants, and every kernel module reads them; numba freezes a global
constant into the machine code of each function that reads it (cache.py keeps the cache honest about that).
"""

from __future__ import annotations

# Columns of the chain table `links`, one row per joint k (its axis turned onto z of its frame):
KIND = 0  # REVOLUTE / PRISMATIC as a float
FRAME = 1  # 12 columns: F_k = after'_{k−1} before'_k as a row-major 3x4 block, so B_k = M_{k−1} F_k (after'_0 = 1)
SIGMA = 13  # 6 columns: Σ' = J'[:3, :3] as (xx yy zz xy xz yz), J' = after'_k J_k after'_kᵀ (link k in frame M_k)
FIRST = 19  # 3 columns: J'[:3, 3] = m c in frame M_k
MASS = 22  # J'[3, 3] = m
GRAVITY_FIRST = 23  # 3 columns: after'_k (m_k r̄_k) from `mass` and `com`: C reads these, as explicit.py does
GRAVITY_MASS = 26  # m_k from `mass`
LINK_COLUMNS = 27

# The loads vector, one array for everything that is not per joint geometry (each array a call unboxes costs time):
# [gravity ḡ | the tip frame in M_n (3x4, row-major) | wrench f, m, in_tip | driven | per joint: viscous, coulomb,
#  smoothing | per joint: armature, viscous, coulomb for q̇ ≥ 0, coulomb for q̇ < 0 (the drives, joint side)],
# in_tip = 1.0 when (f, m) are given in the tip frame, 0.0 in the base frame; driven = 1.0 when any joint has a
# drive (one test per sample instead of one per joint for the chains that have none).
LOAD_GRAVITY = 0
LOAD_TIP = 3
LOAD_WRENCH = 15
LOAD_DRIVEN = 22
LOAD_FRICTION = 23
FRICTION_COLUMNS = 3
DRIVE_COLUMNS = 4

# What the forward pass works out besides Δ_k (a constant at each call site, so the compiler drops the rest):
GEOMETRY = 0  # Δ_k alone (the tip's pose and Jacobian)
BODIES = 1  # and P_k (the mass matrix)
TERMS = 2  # and the wrenches of A_k P_k and V_k P_k, and m_k T_k r̄_k (the terms)

# Columns of the scratch table `work`, one row per joint k, as the forward pass fills them:
WORK_OMEGA = 0  # 3: ω_k and
WORK_V = 3  # 3: v_k of the twist Δ_k (every mode)
WORK_SIGMA = 6  # 6: Σ (xx yy zz xy xz yz),
WORK_MC = 12  # 3: m c and
WORK_M = 15  # m of P_k in the base frame (BODIES)
WORK_INERTIA = 6  # 6: (n, f) of A_k P_k,
WORK_CORIOLIS = 12  # 6: (n, f) of V_k P_k,
WORK_FIRST = 18  # 3: m_k T_k r̄_k and
WORK_GRAVITY_MASS = 21  # m_k, for C (TERMS)
WORK_COLUMNS = 22

# Rows of the inverse-dynamics output block: D q̈, h, C, τ_f, Jᵀw, τ_drive and their sum τ.
ROW_INERTIA, ROW_CORIOLIS, ROW_GRAVITY, ROW_FRICTION, ROW_EXTERNAL, ROW_DRIVE, ROW_TOTAL = range(7)
ROWS = 7
# A plain chain's block (no friction, no wrench, no drives: those terms are exactly 0) holds only D q̈, h, C and τ,
# in rows 0-2 as above and τ in row PLAIN_TOTAL: a large batch then allocates and writes 4/7 of the memory.
PLAIN_TOTAL = 3
PLAIN_ROWS = 4

# The node's shortcut (message.py): its outcomes, and the fields of its `fields` argument: the input's size, where
# its position, velocity and effort arrays start (effort −1: q̈ = 0), where a JointState's header.stamp is (int32
# sec, uint32 nanosec; the input's and the terms message's alike), where τ goes in the command message and the terms
# in the terms message, and whether τ is clamped to the limits.
TAKEN, NOT_TAKEN, CLAMPED = 0, 1, 2
SIZE, POSITION, VELOCITY, EFFORT, STAMP, DATA, TERMS_DATA, CLAMP = range(8)


def load_size(n: int) -> int:
    """The length of the loads vector of an n-joint chain."""
    return LOAD_FRICTION + (FRICTION_COLUMNS + DRIVE_COLUMNS) * n


# A chain's tables and scratch as one buffer, what a chain's entry points take (every array argument a call unboxes
# costs time): [n | links, row-major | loads | work, row-major], cut into its views by algebra.unpack; fast.Kernel
# holds it.
def packed_size(n: int) -> int:
    """The length of the packed buffer of an n-joint chain."""
    return 1 + n * LINK_COLUMNS + load_size(n) + n * WORK_COLUMNS


_IDENTITY = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)  # M_0 = T_0 = 1 as a 3x4 block
