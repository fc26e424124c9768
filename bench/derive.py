"""Time of `robot_dynamics.symbolic.derive` and of its code generation, for 2- to 7-joint chains.

    python bench/derive.py            # two-link, Puma 560 (numeric and symbolic), a generic 4-joint chain
    python bench/derive.py --large    # also the Franka Panda URDF (7 joints, full inertia tensors; minutes)

Each row: best of --repeat runs, each from an empty sympy cache (the machine is shared and noisy; the best run is
the least disturbed) of
derive(), render(python) and render(c) (both with sympy.cse), the number of terms in D, h and C, and whether the
generated Python agrees with the numeric core (explicit method) on random states to 1e-10. Derivation time is a
documented figure, not a test: the tests never assert on time.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
from machine import PANDA_URDF, robots_dir  # bench/machine.py: python puts the script's folder on sys.path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))

import sympy  # noqa: E402
from sympy.core.cache import clear_cache  # noqa: E402

from robot_dynamics import load_model  # noqa: E402
from robot_dynamics.symbolic import ClosedForm, derive, render  # noqa: E402


def best(repeat: int, work: Callable[[], Any]) -> tuple[float, Any]:
    """(the shortest wall time of `repeat` runs, the last result)."""
    times, result = [], None
    for _ in range(repeat):
        clear_cache()  # sympy caches expressions process-wide: without this, runs after the first are not honest
        start = time.perf_counter()
        result = work()
        times.append(time.perf_counter() - start)
    return min(times), result


def term_count(form: ClosedForm) -> int:
    """Terms in the distinct D_ic (c ≥ i), h_icd (c ≤ d) and C_i."""
    n = form.dof
    exprs = [form.D[i, c] for i in range(n) for c in range(i, n)]
    exprs += [form.h[i, c, d] for i in range(n) for c in range(n) for d in range(c, n)]
    exprs += list(form.C)
    return sum(len(sympy.Add.make_args(e)) for e in exprs if e != 0)


def agrees(model: Any, form: ClosedForm, states: int = 10) -> float:
    """The largest |τ_generated − τ_core| / max(1, |τ_core|) over random states."""
    namespace: dict[str, Any] = {}
    exec(render(form, "python"), namespace)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(states):
        q, qd, qdd = rng.uniform(-2, 2, (3, model.dof))
        core = model.inverse_dynamics(q, qd, qdd, method="explicit")
        tau = np.array(namespace["torques"](q, qd, qdd)[0])
        worst = max(worst, float(np.max(np.abs(tau - core.total)) / max(1.0, float(np.max(np.abs(core.total))))))
    return worst


def panda_path() -> Path | None:
    """The Panda URDF of example-robot-data, if that package is installed (bench/machine.py finds it)."""
    found = robots_dir()
    return None if found is None else found / PANDA_URDF


def cases(large: bool) -> list[tuple[str, Callable[[], Any], Any]]:
    """(label, what to derive, the model to check against)."""
    from chains import random_model

    two, puma = ROOT / "config" / "two_link_arm.yaml", ROOT / "config" / "puma560.yaml"
    generic = random_model(np.random.default_rng(5), 4, prismatic_share=0.0)
    out = [
        ("two-link, symbolic", lambda: derive(two, symbolic=True), load_model(two)),
        ("two-link, numeric", lambda: derive(two), load_model(two)),
        ("Puma 560 (6R), numeric", lambda: derive(puma), load_model(puma)),
        ("Puma 560 (6R), symbolic", lambda: derive(puma, symbolic=True), load_model(puma)),
        ("generic 4R (random frames, axes, full inertias)", lambda: derive(generic), generic),
    ]
    path = panda_path()
    if large and path is not None:
        panda = load_model(path, tip_link="panda_link8")
        out.append(("Franka Panda URDF (7R) to panda_link8", lambda: derive(panda), panda))
    elif large:
        print("(example-robot-data not installed: no Panda row)")
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per row; the best is reported (default 3)")
    parser.add_argument("--large", action="store_true", help="add the Panda URDF row (takes minutes)")
    args = parser.parse_args()
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")), platform.processor())
    print(f"machine: {cpu}, {platform.system()} {platform.release()}, Python {platform.python_version()}, sympy {sympy.__version__}")
    print(f"{'model':<48} {'derive':>9} {'python':>9} {'c':>9} {'terms':>7} {'agreement':>10}")
    for label, work, model in cases(args.large):
        repeat = 1 if "Panda" in label else args.repeat
        t_derive, form = best(repeat, work)
        t_python, _ = best(repeat, lambda: render(form, "python"))
        t_c, _ = best(repeat, lambda: render(form, "c"))
        print(f"{label:<48} {t_derive:8.2f}s {t_python:8.2f}s {t_c:8.2f}s {term_count(form):7d} {agrees(model, form):10.1e}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
