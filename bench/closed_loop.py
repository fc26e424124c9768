"""Closed loop in simulation: how much the node's feedforward improves a PD controller's tracking, on a simulated
two-link arm and a simulated Franka Panda.

    .venv/bin/python bench/closed_loop.py              # 2 s of trajectory per case (~1 min)
    .venv/bin/python bench/closed_loop.py --duration 1

For each robot, one node (started from its executable, as a user would) and one MuJoCo model stepped at 1 kHz,
the built-in smooth trajectory, and the same PD gains (critically damped at 20 rad/s per joint) in every case:
PD alone, PD + gravity only (the node's ~/gravity), PD + the node's full feedforward — lockstep, so on sim time and
independent of the machine's load — then the full feedforward free-running on the wall clock (taken from
effort_commands, as a forward effort controller takes it), and with the simulated robot heavier than the node's
model: every link's mass and inertia × 1.1, or a payload the node does not know about. It prints each robot's
error table, then the ratios of the all-joint RMS tracking errors. Target: PD + feedforward ≤ 0.05× PD alone's RMS
on both robots with a matched model.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from machine import PANDA_URDF, describe, robots_dir  # noqa: E402

from robot_dynamics.ros.processes import ENVIRONMENT_KEYS, DomainLease, ros_environment  # noqa: E402
from robot_dynamics.sim import report, session  # noqa: E402
from robot_dynamics.sim.bridge import Topics  # noqa: E402
from robot_dynamics.sim.loop import CaseResult  # noqa: E402
from robot_dynamics.sim.robot import Mismatch, Payload  # noqa: E402

TARGET = 0.05


def cases(payload: Payload) -> tuple[session.Case, ...]:
    return (
        session.case("pd"),
        session.case("gravity"),
        session.case("full"),
        replace(session.case("full", "free"), name="free", label="PD + ff, free-run"),
        replace(session.case("mismatch", mismatch=Mismatch(mass_scale=1.1)), label="PD + ff, mass × 1.1"),
        replace(
            session.case("mismatch", mismatch=Mismatch(payload)), name="payload", label=f"PD + ff, +{payload.mass:g} kg"
        ),
    )


def run_robot(name: str, config: session.SimConfig, env: dict[str, str], log_dir: Path) -> dict[str, CaseResult]:
    prepared = session.prepare(config)
    print(f"\n== {name}: {prepared.model.describe()}")
    print(f"   simulated: {prepared.robots[None].describe()}; {prepared.gains.describe()}")
    started = time.monotonic()
    progress = report.TerminalProgress(rate=config.rate)
    results = session.run(prepared, env, log_dir, progress=progress, say=progress.say)
    print(f"   {len(results)} cases in {time.monotonic() - started:.1f} s of wall time (node start included)\n")
    print(report.error_table(results, prepared.model.joint_names))
    print("\n".join(report.legend(results)))
    return {r.case.name: r for r in results}


def summary(name: str, r: dict[str, CaseResult]) -> list[str]:
    pd, gravity, full, free = r["pd"].rms_all(), r["gravity"].rms_all(), r["full"].rms_all(), r["free"]
    ratio, c = full / pd, free.counts
    verdict = "met" if ratio <= TARGET else "MISSED"
    heavier, payload = r["mismatch"].rms_all() / pd, r["payload"].rms_all() / pd
    per_step = 1e3 * r["full"].wall_time / len(r["full"].t)
    return [
        f"{name}:",
        f"  lockstep  PD + feedforward / PD alone      {ratio:.4f}   target ≤ {TARGET}: {verdict}",
        f"  lockstep  PD + feedforward / PD + gravity  {full / gravity:.4f}   "
        f"(PD + gravity / PD alone {gravity / pd:.4f})",
        f"  free-run  PD + feedforward / PD alone      {free.rms_all() / pd:.4f}   steps on time {c.on_time}, "
        f"held {c.held}, zero {c.zeroed}; {free.overruns} steps started > 1 period late",
        f"  mismatch  PD + feedforward / PD alone      {heavier:.4f} (every link's mass × 1.1), "
        f"{payload:.4f} (+{payload_mass(r['payload']):g} kg payload)",
        f"  lockstep wall time per step, the node's round trip included: {per_step:.2f} ms",
    ]


def payload_mass(result: CaseResult) -> float:
    mismatch = result.case.mismatch
    return mismatch.payload.mass if mismatch is not None and mismatch.payload is not None else 0.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0, help="seconds of trajectory per case (default 2)")
    args = parser.parse_args()
    robots = robots_dir()
    if robots is None:
        print("bench/closed_loop.py: error: example-robot-data is not installed (the Panda's URDF)", file=sys.stderr)
        return 2
    print(
        f"closed loop in simulation: {describe()}, "
        f"MuJoCo {__import__('mujoco').__version__}; {args.duration:g} s per case at 1 kHz"
    )
    log_dir = Path(tempfile.mkdtemp(prefix="bench_closed_loop_"))
    with DomainLease() as lease:
        assert lease.domain_id is not None
        env = ros_environment(lease.domain_id, log_dir, fast_discovery=True)
        os.environ.update({k: env[k] for k in ENVIRONMENT_KEYS if k in env})
        lines: list[str] = []
        for name, path, tip, payload in (
            ("two-link arm", HERE.parent / "config" / "two_link_arm.yaml", None, Payload(0.3)),
            ("Franka Panda", robots / PANDA_URDF, "panda_hand", Payload(1.0, (0.0, 0.0, 0.1))),
        ):
            config = session.SimConfig(
                model_path=path,
                tip_link=tip,
                cases=cases(payload),
                duration=args.duration,
                topics=Topics(namespace="/bench_closed_loop"),
            )
            lines += summary(name, run_robot(name, config, env, log_dir))
    print("\n" + "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
