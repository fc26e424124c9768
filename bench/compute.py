"""Benchmark of the compiled Lagrange–Euler kernel against Pinocchio (from Python), side by side in one run.

    python bench/compute.py            # the full run (a few minutes)
    python bench/compute.py --quick    # fewer repetitions and samples (well under a minute once compiled)

P1  one sample, all terms and the total: our `RobotModel.inverse_dynamics` (the full public call) and the kernel's
    entry point bound to the model's kernel, `fast.terms_call(model.kernel)(q, qd, qdd)` (the same one pass: D q̈,
    h, C, τ_f, Jᵀw and τ), as ratios to Pinocchio computing the same outputs (rnea for the total,
    computeGeneralizedGravity, nonLinearEffects; inertia = rnea − nle, Coriolis = nle − gravity). Target (Panda)
    ≤ 0.5.
P2  batch throughput over N samples: our batch call (the same entry point on (N, n) arrays) against `pin.rnea` in a
    Python loop. Target ≥ 5.
P3  growth of the single-sample time from 6 to 48 joints: the exponent of a log-log least-squares fit. Target ≤ 1.3.

Robots: the lecture's two-link arm (config/two_link_arm.yaml), UR5 and Franka Panda (example-robot-data URDFs; the
Panda to panda_hand with its fingers locked, in Pinocchio too), and random chains of 6, 12, 24 and 48 joints written
as URDF text so that both libraries load the very same robot. Agreement with Pinocchio is printed first.

Repetitions of the methods being compared are interleaved and medians are reported, because the machine is shared
and noisy: times are medians over repetitions, ratios are medians of the per-repetition ratios. Pinocchio and
example-robot-data are bench/test dependencies only; the package never imports them.
"""

from __future__ import annotations

import argparse
import os
import platform
import random
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from compute_robots import SYNTHETIC_SIZES, Robot, build_robots  # bench/compute_robots.py
from machine import cpu_model  # bench/machine.py: python puts the script's folder on sys.path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numba  # noqa: E402
import pinocchio as pin  # noqa: E402

import robot_dynamics  # noqa: E402
from robot_dynamics.dynamics import explicit, fast  # noqa: E402

TARGET_P1, TARGET_P2, TARGET_P3 = 0.5, 5.0, 1.3


# ====================================================================== timing
def interleaved(methods: dict[str, Callable[[], object]], reps: int, calls: int) -> dict[str, np.ndarray]:
    """Seconds per call of each method, one value per repetition; a repetition runs every method in shuffled order."""
    samples: dict[str, list[float]] = {name: [] for name in methods}
    order = list(methods)
    for _ in range(reps):
        random.shuffle(order)
        for name in order:
            fn = methods[name]
            t0 = time.perf_counter()
            for _ in range(calls):
                fn()
            samples[name].append((time.perf_counter() - t0) / calls)
    return {name: np.array(v) for name, v in samples.items()}


def ratio(a: np.ndarray, b: np.ndarray) -> float:
    """Median over repetitions of a / b: each repetition's times were taken moments apart, so load cancels best."""
    return float(np.median(a / b))


def states(n: int, count: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.5, 1.5, (count, n)), rng.uniform(-2, 2, (count, n)), rng.uniform(-5, 5, (count, n))


def pin_terms(pm: pin.Model, pd: pin.Data, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray):
    """Pinocchio's inertia, Coriolis and gravity terms and total: rnea − nle, nle − g, g, rnea."""
    tau = pin.rnea(pm, pd, q, qd, qdd)
    nle = pin.nonLinearEffects(pm, pd, q, qd)
    g = pin.computeGeneralizedGravity(pm, pd, q)
    return tau - nle, nle - g, g.copy(), tau.copy()


def agreement(robot: Robot) -> tuple[float, float]:
    """Max relative difference (ours vs Pinocchio) over a few states: all terms and total; mass matrix vs crba."""
    pm, pd = robot.pin_model, robot.pin_model.createData()
    Q, Qd, Qdd = states(robot.model.dof, 5, seed=99)
    worst_terms = worst_D = 0.0
    for q, qd, qdd in zip(Q, Qd, Qdd):
        t = robot.model.inverse_dynamics(q, qd, qdd)
        for ours, ref in zip((t.inertia, t.coriolis, t.gravity, t.total), pin_terms(pm, pd, q, qd, qdd)):
            worst_terms = max(worst_terms, float(np.max(np.abs(ours - ref)) / max(1.0, np.max(np.abs(ref)))))
        D_ref = pin.crba(pm, pd, q)
        D_ref = np.triu(D_ref) + np.triu(D_ref, 1).T
        D = robot.model.mass_matrix(q)
        worst_D = max(worst_D, float(np.max(np.abs(D - D_ref)) / max(1.0, np.max(np.abs(D_ref)))))
    return worst_terms, worst_D


def p1(robot: Robot, reps: int, calls: int) -> dict[str, np.ndarray]:
    model, kernel, pm = robot.model, robot.model.kernel, robot.pin_model
    pd = pm.createData()
    q, qd, qdd = (np.ascontiguousarray(x[0]) for x in states(model.dof, 1, seed=1))

    def ours_full():
        return model.inverse_dynamics(q, qd, qdd).total

    Q, Qd, Qdd = q[None].copy(), qd[None].copy(), qdd[None].copy()

    def ours_batch_of_one():  # the batch form of the same call, N = 1: it must not cost more
        return model.inverse_dynamics(Q, Qd, Qdd).total

    terms = fast.terms_call(kernel)  # the entry point bound to the kernel once, as RobotModel holds it

    def ours_kernel():
        return terms(q, qd, qdd)

    def pinocchio():
        return pin_terms(pm, pd, q, qd, qdd)

    def pin_rnea():
        return pin.rnea(pm, pd, q, qd, qdd)

    methods = {"full": ours_full, "kernel": ours_kernel, "pin": pinocchio, "batch1": ours_batch_of_one}
    methods["pin_rnea"] = pin_rnea
    for fn in methods.values():
        fn()
    return interleaved(methods, reps, calls)


def p2(robot: Robot, samples: int, reps: int) -> dict[str, np.ndarray]:
    model, kernel, pm = robot.model, robot.model.kernel, robot.pin_model
    pd = pm.createData()
    Q, Qd, Qdd = states(model.dof, samples, seed=2)
    threads = numba.get_num_threads()

    def pin_loop():
        out = np.empty_like(Q)
        for i in range(samples):
            out[i] = pin.rnea(pm, pd, Q[i], Qd[i], Qdd[i])
        return out

    def ours_batch():
        return fast.inverse_dynamics(kernel, Q, Qd, Qdd)

    block = kernel.block(samples)

    def ours_batch_reused():  # the output block allocated once: what a chunked bag tool could do
        return fast.inverse_dynamics(kernel, Q, Qd, Qdd, out=block)

    def ours_batch_serial():
        numba.set_num_threads(1)  # the batch call then takes its one-thread kernel
        try:
            return fast.inverse_dynamics(kernel, Q, Qd, Qdd)
        finally:
            numba.set_num_threads(threads)

    def ours_model_batch():
        return model.inverse_dynamics(Q, Qd, Qdd).total

    methods = {
        "pin_loop": pin_loop, "batch": ours_batch, "reuse": ours_batch_reused, "serial": ours_batch_serial,
        "model": ours_model_batch,
    }  # fmt: skip
    for fn in methods.values():
        fn()
    return {k: v / samples for k, v in interleaved(methods, reps, 1).items()}


def explicit_time(robot: Robot, reps: int) -> float:
    chain = robot.model.chain
    q, qd, qdd = (x[0] for x in states(robot.model.dof, 1, seed=3))
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        explicit.lagrange_terms(chain, q, qd, qdd)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def exponent(sizes: list[int], times: list[float]) -> float:
    """Slope of log t against log n, least squares."""
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


# ====================================================================== report
def machine() -> str:
    cpu = cpu_model()
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return (
        f"machine : {cpu}; {os.cpu_count()} logical cores ({usable} usable); load average {load}\n"
        f"versions: Python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__} "
        f"({numba.get_num_threads()} threads, layer {_threading_layer()}), pinocchio {pin.__version__}, "
        f"robot_dynamics {robot_dynamics.__version__}"
    )


def _threading_layer() -> str:
    try:
        return numba.threading_layer()
    except ValueError:  # no parallel kernel has run yet
        return "not yet chosen"


def table(header: list[str], rows: list[list[str]]) -> None:
    """Print right-aligned columns (the first left-aligned), two spaces in."""
    widths = [max(len(str(x)) for x in column) for column in zip(header, *rows)]
    for row in [header, *rows]:
        cells = [str(row[0]).ljust(widths[0])] + [str(x).rjust(w) for x, w in zip(row[1:], widths[1:])]
        print("  " + "  ".join(cells))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions and samples")
    quick = parser.parse_args().quick
    reps, calls = (11, 200) if quick else (41, 300)
    samples, batch_reps = (20_000, 3) if quick else (100_000, 9)
    explicit_reps = {6: 3, 12: 3, 24: 1} if quick else {6: 7, 12: 5, 24: 3, 48: 1}

    t_start = time.perf_counter()
    robots = build_robots()
    t0 = time.perf_counter()
    for r in robots:  # compile (or load from numba's cache) every kernel before timing anything
        n = r.model.dof
        r.model.inverse_dynamics(*(np.ascontiguousarray(x[0]) for x in states(n, 1, 0)))
        for batch in (2, 2 * fast._PARALLEL_MIN_SAMPLES):
            r.model.inverse_dynamics(*states(n, batch, 0))
        r.model.mass_matrix(np.zeros(n))
    warm = time.perf_counter() - t0

    print("robot_dynamics compute benchmark" + (" (--quick)" if quick else ""))
    print(machine())
    print(f"kernels ready in {warm:.2f} s (compiled, or loaded from numba's on-disk cache)")
    print()
    print("Agreement with Pinocchio: max |ours − pin| / max(1, max |pin|) over 5 random states")
    rows = []
    for r in robots:
        terms, D = agreement(r)
        rows.append([r.name, r.model.dof, f"{terms:.1e}", f"{D:.1e}", r.note])
    table(["robot", "n", "terms+total", "D vs crba", "model"], rows)

    print()
    print(f"P1  one sample, µs per call: median of {reps} interleaved repetitions × {calls} calls")
    print("    full   model.inverse_dynamics(q, qd, qdd).total: the public call (checks, friction, wrench, Terms)")
    print("    kernel fast.terms_call(model.kernel)(q, qd, qdd): the kernel's entry point, its block")
    print("    pin    rnea + nonLinearEffects + computeGeneralizedGravity; inertia = rnea − nle, Coriolis = nle − g")
    print("    N=1    model.inverse_dynamics on (1, n) arrays: the batch form of the public call")
    p1_results, rows = {}, []
    for r in robots:
        t = p1(r, reps, calls)
        p1_results[r.name] = t
        rows.append(
            [r.name, r.model.dof]
            + [f"{np.median(t[k]) * 1e6:.2f}" for k in ("full", "kernel", "batch1", "pin", "pin_rnea")]
            + [f"{ratio(t[k], t['pin']):.2f}" for k in ("full", "kernel")]
            + [f"{ratio(t['batch1'], t['full']):.2f}"]
        )
    table(["robot", "n", "full", "kernel", "N=1", "pin", "pin rnea", "full/pin", "kernel/pin", "N=1/full"], rows)
    panda = p1_results["Panda"]
    print(
        f"  P1 Panda (target ≤ {TARGET_P1}): kernel entry point {ratio(panda['kernel'], panda['pin']):.2f}; "
        f"full public call {ratio(panda['full'], panda['pin']):.2f}; its batch form for N = 1 "
        f"{ratio(panda['batch1'], panda['full']):.2f} × the single call"
    )

    print()
    print(f"P2  batch of {samples} samples, ns per sample: median of {batch_reps} interleaved repetitions")
    threads = numba.get_num_threads()
    print(f"    batch  fast.inverse_dynamics on (N, n) arrays, {threads} threads; serial: the same, 1 thread")
    print("    reuse  the same, filling one output block allocated beforehand (out=): no fresh memory per call")
    print("    model  model.inverse_dynamics(Q, Qd, Qdd).total;  pin loop: out[i] = pin.rnea(...) in a Python loop")
    p2_results, rows = {}, []
    for r in robots:
        t = p2(r, samples, batch_reps)
        p2_results[r.name] = t
        rows.append(
            [r.name, r.model.dof]
            + [f"{np.median(t[k]) * 1e9:.0f}" for k in ("batch", "reuse", "serial", "model", "pin_loop")]
            + [f"{ratio(t['pin_loop'], t[k]):.2f}" for k in ("batch", "reuse", "serial", "model")]
        )
    header = ["robot", "n", "batch", "reuse", "serial", "model", "pin loop", "pin/batch", "pin/reuse", "pin/serial"]
    table([*header, "pin/model"], rows)
    speedup = {name: ratio(t["pin_loop"], t["batch"]) for name, t in p2_results.items()}
    worst = min(speedup, key=speedup.__getitem__)
    panda = p2_results["Panda"]
    print(
        f"  P2 (target ≥ {TARGET_P2}): Panda {speedup['Panda']:.2f}; "
        f"smallest over the robots {speedup[worst]:.2f} ({worst}); for the Panda, {threads} threads give "
        f"{ratio(panda['serial'], panda['batch']):.2f} × one thread on this machine"
    )

    print()
    print("P3  growth with n over the synthetic chains: exponent of a log-log least-squares fit of time against n")
    sizes = list(SYNTHETIC_SIZES)
    synth = {r.model.dof: r for r in robots if r.name.startswith("random-")}
    keys = ("kernel", "full", "pin")
    column = {k: [float(np.median(p1_results[synth[n].name][k])) for n in sizes] for k in keys}
    per_sample = []
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:  # the one-thread batch's time per sample: the kernel's own work, without the per-call overhead
        for n in sizes:
            Q = states(n, 2000, 4)
            kernel = synth[n].model.kernel
            times = interleaved({"batch": lambda: fast.inverse_dynamics(kernel, *Q)}, 5, 3)["batch"]  # noqa: B023 - called in this iteration
            per_sample.append(float(np.median(times)) / 2000)
    finally:
        numba.set_num_threads(threads)
    ex_sizes = [n for n in sizes if n in explicit_reps]
    ex_times = {n: explicit_time(synth[n], explicit_reps[n]) for n in ex_sizes}
    rows = [
        [n] + [f"{column[k][i] * 1e6:.2f}" for k in ("kernel", "full")]
        + [f"{per_sample[i] * 1e6:.3f}", f"{column['pin'][i] * 1e6:.2f}",
         f"{ex_times[n] * 1e3:.1f}" if n in ex_times else "—"]
        for i, n in enumerate(sizes)
    ]  # fmt: skip
    table(["n", "kernel µs", "full µs", "1-thread batch µs/sample", "pin µs", "explicit ms"], rows)
    fits = {k: exponent(sizes, v) for k, v in column.items()}
    print(
        f"  exponent (target ≤ {TARGET_P3}): kernel entry point {fits['kernel']:.2f}; full call {fits['full']:.2f}; "
        f"1-thread batch per sample {exponent(sizes, per_sample):.2f}; "
        f"Pinocchio {fits['pin']:.2f}"
    )
    print(
        f"  explicit form, for the record: exponent {exponent(ex_sizes, list(ex_times.values())):.2f} over n = "
        f"{', '.join(map(str, ex_sizes))} with {', '.join(str(explicit_reps[n]) for n in ex_sizes)} repetition(s)"
        + ("" if 48 in ex_sizes else "; n = 48 is left out in --quick")
    )
    print()
    print(f"total bench time {time.perf_counter() - t_start:.0f} s; numba threading layer {_threading_layer()}")


if __name__ == "__main__":
    main()
