"""The node under abuse, over DDS: fuzz, flood and soak figures, each against its target.

    python bench/robustness.py                  # fuzz, flood, a 30-minute soak (~35 min): the figures the README quotes
    python bench/robustness.py --minutes 2      # the same with a 2-minute soak
    python bench/robustness.py --only flood     # one part: fuzz, flood or soak

Each part is three processes on this machine plus this orchestrator (which only samples /proc): a publisher of
Panda JointStates (`--role publisher`), the node (`inverse_dynamics_node --ros-args --params-file
config/panda_node.yaml`, a fresh one per part) and a receiver of `effort_commands` and /diagnostics
(`--role receiver`); the roles' plumbing is bench/node_latency.py's. Every input is stamped with the publisher's
wall clock as it is published; the receiver tells which input a command answers by its content (the exact bytes of
τ, computed beforehand with the node's own pipeline; the inputs repeat after PERIOD samples, and arrival order
resolves the repeat), so an input's age at the receiver is arrival − stamp, an upper bound of its age when the
node published the command.

- fuzz: raw bytes on joint_states (random bytes; rclpy-serialized JointStates with odd names and lengths, NaN, Inf,
  1e308, truncated, bit-flipped, re-headed, extended), then a valid stream. Targets: nothing non-finite published,
  every input counted (received = sent = processed + rejected), every valid input answered, the node alive, and
  no line on its stderr outside its own throttled logging, no warning longer than LONGEST_LINE characters.
- flood: 1 kHz, then `--flood-rate` (10 kHz) for `--flood-seconds`, then 1 kHz again; the node with its default
  settings. Target: after the flood ends, the oldest input behind any command published is under 10 ms.
- soak: `--minutes` at 1 kHz, reliable QoS with `--depth` on both sides. Targets: the node's RSS
  (/proc/<pid>/status) grows by less than 5 MB after the first minute, 0 inputs lost, the node alive.

Two shared cores carry three Python processes: a figure the harness may have limited (the publisher below its
rate, the CPUs saturated) says so.
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from machine import describe  # bench/machine.py
from node_latency import (  # bench/node_latency.py: the roles' plumbing
    cpu_seconds,
    init_rclpy,
    leave_cleanly,
    make_receiver_executor,
    qos,
    stop_event,
    trajectory_samples,
    wait_for_line,
)
from robustness_figures import PERIOD, flood_figures, fuzz_figures, soak_figures  # bench/robustness_figures.py

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from robot_dynamics.ros.processes import DomainLease, ManagedProcess, node_process, ros_environment  # noqa: E402

NS = 1_000_000_000
PANDA_PARAMS = ROOT / "config" / "panda_node.yaml"
VALID_AFTER_FUZZ = 200


# ---------------------------------------------------------------------------------------------- inputs
def valid_inputs(count: int) -> list[bytes]:
    """`count` distinct Panda JointStates (effort = q̈), serialized by rclpy, stamps to be filled in."""
    from rclpy.serialization import serialize_message

    from robot_dynamics.ros.messages import joint_state_from_arrays

    names, q, qd, qdd = trajectory_samples(count, 1000.0)
    return [bytes(serialize_message(joint_state_from_arrays(names, q[k], qd[k], qdd[k]))) for k in range(count)]


def fuzz_inputs(count: int, seed: int = 12) -> list[bytes]:
    """Raw messages of every kind of damage; never empty (a publisher that sends 0 bytes silences itself in DDS)."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    rng = np.random.default_rng(seed)
    names = ["panda_joint1", "panda_joint2", "panda_joint7", "", "é", "x" * 70_000, "panda_joint1", "joint"]
    values = [0.0, 1.0, -2.5, np.nan, np.inf, -np.inf, 1e308, -1e308, 5e-324]
    templates = []
    for _ in range(400):
        msg = JointState()
        msg.name = [names[i] for i in rng.integers(0, len(names), rng.integers(0, 9))]
        msg.position, msg.velocity, msg.effort = (
            [values[i] for i in rng.integers(0, 9, rng.integers(0, 9))] for _ in range(3)
        )
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(rng.integers(-(2**31), 2**31)), int(rng.integers(0, 2**32))
        templates.append(bytes(serialize_message(msg)))
    out = []
    for _ in range(count):
        data = bytearray(templates[rng.integers(0, len(templates))])
        kind = rng.integers(0, 6)
        if kind == 0:
            data = bytearray(rng.integers(0, 256, rng.integers(1, 300), dtype=np.uint8).tobytes())
        elif kind == 1:
            del data[rng.integers(1, len(data)) :]
        elif kind == 2:
            for at in rng.integers(0, len(data), rng.integers(1, 9)):
                data[at] ^= 1 << int(rng.integers(0, 8))
        elif kind == 3:  # other encapsulations: big-endian CDR, parameter lists, nonsense
            data[:4] = [b"\x00\x00\x00\x00", b"\x00\x02\x00\x00", b"\x00\x03\x00\x00", b"\xff\xff\xff\xff"][
                rng.integers(0, 4)
            ]
        elif kind == 4:
            at = int(rng.integers(4, max(5, len(data) - 4)))
            data[at : at + 4] = b"\xff\xff\xff\x7f"
        out.append(bytes(data))
    return out


def expected_table(count: int, params: Path) -> dict[bytes, int]:
    """τ's bytes of input k (k < count) → k, computed as the node with `params` computes it."""
    from robot_dynamics.cdr.decode import JointStateValues
    from robot_dynamics.feedforward.pipeline import FeedforwardPipeline
    from robot_dynamics.ros.config import configure
    from robot_dynamics.ros.model_file import load_configured_model
    from robot_dynamics.ros.params_file import read_params_file

    config = configure(read_params_file(params, "/inverse_dynamics"))
    pipeline = FeedforwardPipeline(
        config.applied_to(load_configured_model(config)), config.joints or (), config.settings()
    )
    names, q, qd, qdd = trajectory_samples(count, 1000.0)
    return {
        pipeline.evaluate_one(JointStateValues(k, "", tuple(names), q[k], qd[k], qdd[k])).command.tobytes(): k
        for k in range(count)
    }


# ---------------------------------------------------------------------------------------------- roles (subprocesses)
def phases(args: argparse.Namespace) -> list[tuple[str, float, int]]:
    """(name, rate Hz, inputs) of the part's schedule."""
    if args.part == "fuzz":
        return [("fuzz", args.fuzz_rate, args.fuzz_count), ("valid", 100.0, VALID_AFTER_FUZZ)]
    warm = ("warm-up", 1000.0, 3000)
    if args.part == "flood":
        flood = ("flood", args.flood_rate, int(args.flood_rate * args.flood_seconds))
        return [warm, flood, ("after", 1000.0, 3000)]
    return [warm, ("soak", 1000.0, int(args.minutes * 60_000))]


def role_publisher(args: argparse.Namespace) -> int:
    """Publish the part's phases on schedule, each input stamped with the wall clock as it goes out."""
    rclpy = init_rclpy()
    from rclpy.duration import Duration
    from sensor_msgs.msg import JointState

    stop = stop_event()
    plan = phases(args)
    valid = valid_inputs(VALID_AFTER_FUZZ if args.part == "fuzz" else PERIOD)
    fuzz = fuzz_inputs(args.fuzz_count) if args.part == "fuzz" else []
    node = rclpy.create_node("robustness_publisher")
    pub = node.create_publisher(JointState, "joint_states", qos("reliable", args.depth))
    while pub.get_subscription_count() < 1 and not stop.is_set():
        time.sleep(0.05)
    time.sleep(1.0)  # the node's side of the match, too (a volatile message before it would be lost)
    total = sum(n for _, _, n in plan)
    stamps = np.zeros(total, dtype=np.int64)
    lag = np.zeros(total, dtype=np.int64)  # how late each went out against its schedule, ns
    bounds = []
    k = 0
    print("ready", flush=True)
    for name, rate, count in plan:
        start = time.monotonic_ns()
        first = k
        for j in range(count):
            if stop.is_set():
                break
            due = start + int(j * NS / rate)
            while (delay := due - time.monotonic_ns()) > 0:
                time.sleep(delay / NS)
            lag[k] = time.monotonic_ns() - due
            raw = fuzz[j] if name == "fuzz" else valid[(j if name == "valid" else k) % len(valid)]
            now = time.time_ns()
            if name != "fuzz":
                buf = bytearray(raw)
                struct.pack_into("<iI", buf, 4, *divmod(now, NS))  # after the 4-byte CDR encapsulation header
                raw = bytes(buf)
            stamps[k] = now
            pub.publish(raw)
            k += 1
        bounds.append(
            {
                "name": name,
                "first": first,
                "count": k - first,
                "rate": rate,
                "start_ns": int(stamps[first]) if k > first else 0,
                "end_ns": int(stamps[k - 1]) if k else 0,
            }
        )
    pub.wait_for_all_acked(Duration(seconds=2.0))
    np.savez(args.output, stamps=stamps[:k], lag=lag[:k])
    Path(args.output + ".json").write_text(json.dumps(bounds))
    print("done", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def role_receiver(args: argparse.Namespace) -> int:
    """Record (input residue, arrival) of every effort_commands message, count non-finite ones, keep the node's
    last /diagnostics counts; save at SIGINT."""
    period = VALID_AFTER_FUZZ if args.part == "fuzz" else PERIOD
    params = Path(args.params)
    table = expected_table(period, params)
    rclpy = init_rclpy()
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64MultiArray

    from robot_dynamics.ros.diagnostics import values_of

    stop = stop_event()
    node = rclpy.create_node("robustness_receiver")
    capacity = args.capacity
    residue = np.full(capacity, -1, dtype=np.int64)
    arrival = np.zeros(capacity, dtype=np.int64)
    state: dict[str, Any] = {"n": 0, "non_finite": 0, "diagnostics": {}}

    def on_command(msg: Any) -> None:
        t = time.time_ns()
        data = msg.data
        i = state["n"]
        if i < capacity:
            residue[i], arrival[i] = table.get(data.tobytes(), -1), t
        state["n"] = i + 1
        if not np.isfinite(data).all():
            state["non_finite"] += 1

    def on_diagnostics(msg: Any) -> None:
        for status in msg.status:
            if status.name.endswith(": inverse dynamics"):
                state["diagnostics"] = values_of(msg)

    node.create_subscription(Float64MultiArray, "effort_commands", on_command, qos("reliable", args.depth))
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 10)
    executor = make_receiver_executor("events")
    executor.add_node(node)
    print("ready", flush=True)
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.05)
    m = min(state["n"], capacity)
    np.savez(args.output, residue=residue[:m], arrival=arrival[:m])
    summary = {"received": state["n"], "non_finite": state["non_finite"], "diagnostics": state["diagnostics"]}
    Path(args.output + ".json").write_text(json.dumps(summary))
    print("saved", flush=True)
    return leave_cleanly(rclpy, node, executor)


# ---------------------------------------------------------------------------------------------- one part
def part_command(role: str, args: argparse.Namespace, output: Path, params: Path, capacity: int = 0) -> list[str]:
    return [
        sys.executable,
        str(Path(__file__).resolve()),
        "--role",
        role,
        "--part",
        args.part,
        "--output",
        str(output),
        "--params",
        str(params),
        "--depth",
        str(args.depth),
        "--capacity",
        str(capacity),
        "--minutes",
        str(args.minutes),
        "--flood-rate",
        str(args.flood_rate),
        "--flood-seconds",
        str(args.flood_seconds),
        "--fuzz-count",
        str(args.fuzz_count),
        "--fuzz-rate",
        str(args.fuzz_rate),
    ]


def node_arguments(args: argparse.Namespace) -> list[str]:
    """The node's command line: panda_node.yaml; the flood keeps every default, the others get the deep queues."""
    ros_args = ["--params-file", str(PANDA_PARAMS)]
    depth = args.flood_depth if args.part == "flood" else args.depth
    if depth:
        for topic, kind in (("/joint_states", "subscription"), ("/effort_commands", "publisher")):
            ros_args += ["-p", f"qos_overrides.{topic}.{kind}.depth:={depth}"]
    return ros_args


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def run_part(args: argparse.Namespace, env: dict[str, str], work: Path) -> dict[str, Any]:
    """Start receiver, node and publisher; sample the node's RSS and the CPUs until the publisher is done."""
    tag = f"{args.part}{args.flood_depth or ''}"
    plan = phases(args)
    total = sum(n for _, _, n in plan)
    receiver = ManagedProcess(
        part_command("receiver", args, work / f"{tag}_received.npz", PANDA_PARAMS, 2 * total),
        env,
        work / f"{tag}_receiver.log",
    )
    publisher = ManagedProcess(
        part_command("publisher", args, work / f"{tag}_sent.npz", PANDA_PARAMS), env, work / f"{tag}_publisher.log"
    )
    node = node_process(node_arguments(args), env, work / f"{tag}_node.log")
    rss: list[tuple[int, float]] = []  # (wall ns, MB)
    try:
        receiver.start()
        wait_for_line(receiver, "ready", 120)
        node.start()
        wait_for_line(node, "[INFO]", 60)
        publisher.start()
        wait_for_line(publisher, "ready", 120)
        cpu0 = cpu_seconds([receiver.pid, publisher.pid, node.pid])
        while not any(line.startswith("done") for line in publisher.output().splitlines()):
            if not publisher.running():
                raise RuntimeError(f"the publisher exited:\n{publisher.output()[-3000:]}")
            if node.running():
                rss.append((time.time_ns(), rss_mb(node.pid)))
            time.sleep(1.0)
        cpu1 = cpu_seconds([receiver.pid, publisher.pid, node.pid])
        time.sleep(1.5)  # the last commands, and a /diagnostics period that has counted every input
        alive = node.running()
        code, stop_s = node.signal_and_wait(timeout=5.0)
        receiver.signal_and_wait(timeout=10.0)
    finally:
        for p in (publisher, node, receiver):
            p.stop()
    sent = np.load(work / f"{tag}_sent.npz")
    got = np.load(work / f"{tag}_received.npz")
    wall = max(cpu1[2] - cpu0[2], 1e-9)
    return {
        "plan": json.loads(Path(str(work / f"{tag}_sent.npz") + ".json").read_text()),
        "stamps": sent["stamps"],
        "lag": sent["lag"],
        "residue": got["residue"],
        "arrival": got["arrival"],
        "receiver": json.loads(Path(str(work / f"{tag}_received.npz") + ".json").read_text()),
        "rss": rss,
        "alive": alive,
        "exit": code,
        "stop_s": stop_s,
        "log": node.output(),
        "busy": (cpu1[0] - cpu0[0]) / wall,
        "ours": (cpu1[1] - cpu0[1]) / wall,
    }


# ---------------------------------------------------------------------------------------------- the orchestrator
def orchestrate(args: argparse.Namespace) -> int:
    import os

    work = Path(tempfile.mkdtemp(prefix="robustness_"))
    cpus = os.cpu_count() or 1
    flood_depths = [int(d) for d in args.flood_depths.split(",") if d.strip()]
    verdict: dict[str, bool] = {}
    print(f"machine: {describe()}")
    with DomainLease() as lease:
        assert lease.domain_id is not None
        env = ros_environment(lease.domain_id, work / "ros_log")
        runs = [(part, depth) for part in args.parts for depth in (flood_depths if part == "flood" else [0])]
        for part, depth in runs:
            args.part, args.flood_depth = part, depth
            run = run_part(args, env, work)
            if part == "fuzz":
                lines, v = fuzz_figures(run, cpus)
            elif part == "flood":
                lines, v = flood_figures(run, args, cpus)
            else:
                lines, v = soak_figures(run, args, cpus)
            print("\n".join(lines), flush=True)
            verdict |= v
    missed = [k for k, v in verdict.items() if not v]
    print("targets: " + "; ".join(f"{k}: {'yes' if v else 'NO'}" for k, v in verdict.items()))
    print(f"missed: {', '.join(missed) if missed else 'none'}")
    print(f"logs: {work}")
    return 0


def main() -> int:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--only", choices=("fuzz", "flood", "soak"), action="append", help="run only this part (repeatable)")
    p.add_argument("--minutes", type=float, default=30.0, help="soak length at 1 kHz (default 30)")
    p.add_argument(
        "--depth", type=int, default=1000, help="history depth, both sides, for fuzz and soak (default 1000)"
    )
    p.add_argument("--flood-rate", type=float, default=10_000.0, help="inputs per second in the flood (default 10000)")
    p.add_argument("--flood-seconds", type=float, default=10.0, help="length of the flood (default 10)")
    p.add_argument(
        "--flood-depths",
        default="0,1000",
        help="the node's input and output depth in each flood run, comma-separated; 0: the node's default "
        "(10), the target's setting (default 0,1000: also with the soak's deep queues)",
    )
    p.add_argument("--flood-depth", type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument("--fuzz-count", type=int, default=20_000, help="raw messages in the fuzz (default 20000)")
    p.add_argument("--fuzz-rate", type=float, default=2000.0, help="their rate, Hz (default 2000)")
    # internal: the roles this script runs as subprocesses
    p.add_argument("--role", choices=("publisher", "receiver"), help=argparse.SUPPRESS)
    p.add_argument("--part", choices=("fuzz", "flood", "soak"), help=argparse.SUPPRESS)
    p.add_argument("--output", help=argparse.SUPPRESS)
    p.add_argument("--params", help=argparse.SUPPRESS)
    p.add_argument("--capacity", type=int, default=0, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.role:
        return {"publisher": role_publisher, "receiver": role_receiver}[args.role](args)
    args.parts = args.only or ["fuzz", "flood", "soak"]
    return orchestrate(args)


if __name__ == "__main__":
    sys.exit(main())
