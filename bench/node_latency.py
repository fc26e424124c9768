"""Latency of the inverse_dynamics node over DDS, as ratios to a bare relay node measured the same way.

    python bench/node_latency.py            # 3 node runs and 3 relay runs, alternating, 20 s each (~2.5 min)
    python bench/node_latency.py --quick    # 1 + 1 runs of 5 s

Every run is three processes on this machine plus this orchestrator (which only waits):
- a publisher of 7-DoF sensor_msgs/JointState at 1 kHz (the Panda's joints along a smooth trajectory, effort = q̈),
  stamped with the wall clock at the moment of publishing;
- the node under test: `inverse_dynamics_node --ros-args --params-file config/panda_node.yaml` with every term
  topic on (~/torques, inertia, coriolis, gravity, friction, external, mass_matrix) and its default executor
  (rclpy.experimental.EventsExecutor in a spin_once loop; `--executor single_threaded` for rclpy's default) — or
  the bare relay, which copies the input's positions into a Float64MultiArray and does nothing else (on the
  node's own EventsExecutor spin_once loop, the fastest rclpy allows here; `--relay-executor single_threaded`:
  rclpy's default executor and `rclpy.spin`);
- a receiver of `effort_commands` that records arrival times (wall clock; EventsExecutor, the lighter instrument).
Which input an output answers is found by its content: the receiver precomputes, with the node's own pipeline,
the exact bytes of τ for every input (for the relay: of the positions), so latency = arrival − input stamp per
message, and any input without an output is lost. The first `--warmup` seconds are published before the measured
window, with the node started right after the publisher: its start to first output is measured too.

The node builds ~/torques, the term topics and ~/mass_matrix only for matched subscribers (they are volatile: an
unmatched message is dropped by DDS anyway), so in these three processes they cost it nothing; `--listen-terms`
adds a fourth process that takes all of them as bytes, the cost when someone records or inspects every term.
`--relay-executor events` runs the relay on the node's own executor, to separate executor from node.

The machine is shared and noisy (a bare relay's p99 varied 1.2–11 ms between runs), so node and relay runs
alternate and the verdict is on medians of their ratios. Targets: median p50 and p99 ratios ≤ 1.2; the node loses
no more than the relay; 0 lost with reliable QoS and a deep queue (the default here: reliable, depth 100); node
start to first output ≤ 2 s. "others CPU" is how many CPUs' worth of time processes outside the run used meanwhile;
"CPU µs/input" the node's (or relay's) own CPU time, all threads, per measured input.
Start to first output is the process's start-up plus DDS discovery, which here takes 0.1–3 s after a participant
appears, for the relay as much as for the node: hence "ready" (the node's own start-up, to its log line) beside it.
`--fast-discovery` makes every process announce itself every 0.2 s instead of Fast DDS's 3 s.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from latency_report import COLUMNS, RunResult, row, summary  # bench/latency_report.py
from latency_roles import NODE_OVERRIDES, NS, PANDA_PARAMS, ROLES, trajectory_samples  # bench/latency_roles.py
from machine import describe  # bench/machine.py

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from robot_dynamics.ros.processes import DomainLease, ManagedProcess, node_process, ros_environment  # noqa: E402


# ---------------------------------------------------------------------------------------------- the orchestrator
def role_command(role: str, args: argparse.Namespace, output: Path, kind: str = "") -> list[str]:
    cmd = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--role",
        role,
        "--output",
        str(output),
        "--count",
        str(args.count),
        "--rate",
        str(args.rate),
        "--reliability",
        args.reliability,
        "--depth",
        str(args.depth),
        "--receiver-executor",
        args.receiver_executor,
        "--relay-executor",
        args.relay_executor,
    ]
    if args.listen:
        cmd += ["--listen-terms", args.listen]
    return cmd + (["--kind", kind] if kind else [])


def wait_for_line(process: ManagedProcess, word: str, timeout: float) -> str:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for line in process.output().splitlines():
            if line.startswith(word):
                return line
        if not process.running():
            raise RuntimeError(
                f"{process.args[3] if len(process.args) > 3 else process.args}: exited:\n{process.output()[-3000:]}"
            )
        time.sleep(0.02)
    raise RuntimeError(f"no '{word}' within {timeout:g} s:\n{process.output()[-3000:]}")


def node_ros_args(args: argparse.Namespace) -> list[str]:
    def value(v: Any) -> str:
        if isinstance(v, bool):
            return str(v).lower()
        if isinstance(v, list):
            return "[" + ",".join(str(float(x)) for x in v) + "]"
        return str(v)

    from robot_dynamics.feedforward.outputs import OUTPUTS

    # QoS through rclpy's qos_overrides, for the input and every output as the node resolves them (root namespace)
    entities = [("/joint_states", "subscription")]
    entities += [("/" + o.topic.replace("~/", "inverse_dynamics/"), "publisher") for o in OUTPUTS]
    qos = {}
    for topic, kind in entities:
        qos[f"qos_overrides.{topic}.{kind}.depth"] = args.depth
        qos[f"qos_overrides.{topic}.{kind}.reliability"] = args.reliability
    overrides = NODE_OVERRIDES | qos | {"executor": args.executor, "terms_decimation": args.terms_decimation}
    ros_args = ["--params-file", str(PANDA_PARAMS)]
    for k, v in overrides.items():
        ros_args += ["-p", f"{k}:={value(v)}"]
    return ros_args


def one_run(kind: str, i: int, args: argparse.Namespace, env: dict[str, str], work: Path) -> RunResult:
    tag = f"{kind}{i}"
    receiver = ManagedProcess(
        role_command("receiver", args, work / f"{tag}_received.npz", kind), env, work / f"{tag}_receiver.log"
    )
    listener = (
        ManagedProcess(role_command("listener", args, work / "unused"), env, work / f"{tag}_listener.log")
        if args.listen
        else None
    )
    publisher = ManagedProcess(
        role_command("publisher", args, work / f"{tag}_stamps.npy"), env, work / f"{tag}_publisher.log"
    )
    if kind == "node":
        under_test = node_process(node_ros_args(args), env, work / f"{tag}_node.log")
    else:
        under_test = ManagedProcess(role_command("relay", args, work / "unused"), env, work / f"{tag}_relay.log")
    processes = [receiver, publisher, under_test] + ([listener] if listener else [])
    try:
        receiver.start()
        wait_for_line(receiver, "ready", 120)
        if listener:
            listener.start()
            wait_for_line(listener, "ready", 60)
        publisher.start()
        wait_for_line(publisher, "ready", 60)
        started_ns = time.time_ns()
        under_test.start()
        ours = [p.pid for p in processes]
        load0 = cpu_seconds(ours)
        time.sleep(max(0.0, args.warmup - (time.time_ns() - started_ns) / NS))  # into the measured window
        own0 = cpu_seconds([under_test.pid])[1]
        wait_for_line(publisher, "done", args.count / args.rate + 120)
        own1 = cpu_seconds([under_test.pid])[1]
        load1 = cpu_seconds(ours)
        others_cpu = max(0.0, ((load1[0] - load0[0]) - (load1[1] - load0[1])) / max(load1[2] - load0[2], 1e-9))
        time.sleep(0.5)  # the last outputs in flight
        code, stop_s = under_test.signal_and_wait(signal.SIGINT, timeout=5.0)
        receiver.signal_and_wait(signal.SIGINT, timeout=10.0)
        if listener:
            listener.signal_and_wait(signal.SIGINT, timeout=10.0)
    finally:
        for p in processes:
            p.stop()
    publish_seconds = float(wait_for_line(publisher, "done", 1).split()[1])
    ready_s = float("nan")
    for line in under_test.output().splitlines():
        if "]: ready: " in line:  # "[INFO] [<wall clock s>] [inverse_dynamics]: ready: ..."
            ready_s = float(line.split("]")[1].strip(" [")) - started_ns / NS
            break
    stamps = np.load(work / f"{tag}_stamps.npy")
    rec = np.load(work / f"{tag}_received.npz")
    index, arrival = rec["index"], rec["arrival"]
    ok = index >= 0
    first_output_s = (arrival[ok].min() - started_ns) / NS if ok.any() else float("nan")
    measured = ok & (index >= args.warmup_count)
    seen = np.zeros(args.count, dtype=bool)
    latency = np.full(args.count, np.nan)
    seen[index[measured]] = True
    latency[index[measured]] = (arrival[measured] - stamps[index[measured]]) / 1e6
    window = slice(args.warmup_count, args.count)
    lat = latency[window][seen[window]]
    sent = args.count - args.warmup_count
    received = int(seen[window].sum())
    pct = np.percentile(lat, [50, 99]) if len(lat) else [float("nan")] * 2
    return RunResult(
        kind=kind,
        index=i,
        sent=sent,
        received=received,
        lost=sent - received,
        unmatched=int(rec["unmatched"]),
        p50_ms=float(pct[0]),
        p99_ms=float(pct[1]),
        max_ms=float(np.max(lat)) if len(lat) else float("nan"),
        first_output_s=float(first_output_s),
        ready_s=ready_s,
        publish_rate_hz=args.count / publish_seconds,
        stop_s=stop_s,
        others_cpu=others_cpu,
        cpu_us_per_input=(own1 - own0) / sent * 1e6,
        exit_code=code,
        term_messages_per_input=listened(listener) / args.count,
    )


def listened(listener: ManagedProcess | None) -> int:
    """How many term-topic messages the listener took in the whole run (0 without a listener)."""
    if listener is None:
        return 0
    for line in listener.output().splitlines():
        if line.startswith("counts "):
            return sum(json.loads(line[len("counts ") :]).values())
    raise RuntimeError(f"the listener reported no counts:\n{listener.output()[-2000:]}")


def cpu_seconds(pids: list[int]) -> tuple[float, float, float]:
    """(CPU seconds the whole machine has been busy, CPU seconds of `pids` and their threads, wall time) now."""
    tick = os.sysconf("SC_CLK_TCK")
    fields = Path("/proc/stat").read_text().splitlines()[0].split()[1:]
    busy = sum(int(v) for i, v in enumerate(fields[:8]) if i not in (3, 4)) / tick  # all but idle and iowait
    own = 0.0
    for pid in pids:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            own += (int(stat[11]) + int(stat[12])) / tick
        except (OSError, IndexError):
            pass
    return busy, own, time.monotonic()


def orchestrate(args: argparse.Namespace) -> int:
    work = Path(tempfile.mkdtemp(prefix="node_latency_"))
    results: list[RunResult] = []
    with DomainLease() as lease:
        assert lease.domain_id is not None
        env = ros_environment(lease.domain_id, work / "ros_log", fast_discovery=args.fast_discovery)
        print(f"machine: {describe()}")
        print(
            f"inputs: 7-DoF JointState at {args.rate:g} Hz, {args.duration:g} s measured after "
            f"{args.warmup:g} s of warm-up; "
            f"QoS {args.reliability}, depth {args.depth}; node executor: {args.executor}; "
            f"relay executor: {args.relay_executor}; "
            f"term topics {'taken by a listener' if args.listen else 'without subscribers'} "
            f"(terms_decimation {args.terms_decimation}); receiver: {args.receiver_executor} executor; "
            f"ROS_DOMAIN_ID {lease.domain_id}, localhost only; "
            f"DDS participant announcements every "
            f"{'0.2 s (--fast-discovery)' if args.fast_discovery else '3 s (Fast DDS default)'}"
        )
        print(COLUMNS)
        for i in range(args.runs):
            for kind in ("node", "relay"):
                r = one_run(kind, i, args, env, work)
                results.append(r)
                print(row(r), flush=True)
    summary(results, args.reliability)
    if args.json:
        Path(args.json).write_text(
            json.dumps({"machine": describe(), "args": vars(args), "runs": [asdict(r) for r in results]}, indent=2)
        )
    print(f"logs: {work}")
    return 0


def compare_decoders(count: int = 20000, repeats: int = 5) -> int:
    """The node's input decoding measured alone, in this process: the same Panda JointStates (rclpy-serialized, as
    a publisher sends them) through the CDR reader the node uses, and through rclpy's deserializer plus the
    conversion to arrays it would need instead. Best of `repeats`, µs per message, and their ratio."""
    from rclpy.serialization import serialize_message

    from robot_dynamics.cdr.decode import JointStateReader
    from robot_dynamics.ros.messages import deserialized_values, joint_state_from_arrays

    names, q, qd, qdd = trajectory_samples(count, 1000.0)
    raws = [
        bytes(serialize_message(joint_state_from_arrays(names, q[k], qd[k], qdd[k], stamp_ns=k))) for k in range(count)
    ]
    reader = JointStateReader()

    def best(decode: Any) -> float:
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            for raw in raws:
                decode(raw)
            times.append((time.perf_counter() - t0) / count * 1e6)
        return min(times)

    ours, theirs = best(reader.read), best(deserialized_values)
    print(
        f"input decoding alone, {count} Panda JointStates, best of {repeats}: CDR reader {ours:.2f} µs/msg, "
        f"rclpy deserializer + arrays {theirs:.2f} µs/msg; ratio {ours / theirs:.2f} "
        f"(saves {theirs - ours:.1f} µs per input)"
    )
    return 0


def main() -> int:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--runs", type=int, default=3, help="node runs (and as many relay runs), alternating (default 3)")
    p.add_argument("--duration", type=float, default=20.0, help="measured seconds per run (default 20)")
    p.add_argument(
        "--warmup",
        type=float,
        default=6.0,
        help="seconds published before the measured window, the node starting at once: "
        "more than the 1-4 s that start-up and DDS discovery take here (default 6)",
    )
    p.add_argument("--rate", type=float, default=1000.0, help="input rate, Hz (default 1000)")
    p.add_argument("--reliability", choices=("reliable", "best_effort"), default="reliable")
    p.add_argument("--depth", type=int, default=100, help="history depth of every endpoint (default 100)")
    p.add_argument(
        "--executor",
        choices=("events", "single_threaded"),
        default="events",
        help="the node's executor (default events)",
    )
    p.add_argument(
        "--receiver-executor",
        choices=("single_threaded", "events"),
        default="events",
        help="the receiver's executor (the measuring instrument; default events: less overhead of its own)",
    )
    p.add_argument(
        "--relay-executor",
        choices=("single_threaded", "events"),
        default="events",
        help="the relay's executor (default events: the node's own EventsExecutor in a spin_once loop, the "
        "fastest bare relay rclpy allows here; single_threaded: rclpy's default executor with spin())",
    )
    p.add_argument(
        "--fast-discovery",
        action="store_true",
        help="Fast DDS participant announcements every 0.2 s instead of 3 s, for every process (an XML profile)",
    )
    p.add_argument(
        "--listen-terms",
        dest="listen",
        nargs="?",
        const="terms",
        default="",
        choices=("terms", "topics"),
        help="add a listener process that takes every term at every input, as bytes: `terms` (the default "
        "when given) through the node's ~/terms topic, the one the README recommends — and in relay runs the "
        "relay republishes its input on /relay/terms for it, so both do the same I/O —; `topics` through the "
        "seven per-term topics (torques, five terms, mass matrix), as `ros2 bag record` would. Without it "
        "(the default, the issue's three processes) the term topics cost the node nothing",
    )
    p.add_argument(
        "--terms-decimation",
        type=int,
        default=1,
        help="the node's terms_decimation: term topics for every n-th input (default 1: every input)",
    )
    p.add_argument("--quick", action="store_true", help="1 + 1 runs of 5 s")
    p.add_argument("--json", default="", help="also write the results here")
    p.add_argument(
        "--decoders",
        action="store_true",
        help="only time the node's input decoding alone: its CDR reader against rclpy's deserializer",
    )
    # internal: the roles this script runs as subprocesses
    p.add_argument("--role", choices=("publisher", "receiver", "relay", "listener"), help=argparse.SUPPRESS)
    p.add_argument("--kind", choices=("node", "relay"), help=argparse.SUPPRESS)
    p.add_argument("--output", help=argparse.SUPPRESS)
    p.add_argument("--count", type=int, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.quick:
        args.runs, args.duration = 1, 5.0
    if args.decoders:
        return compare_decoders()
    if args.role:
        return ROLES[args.role](args)
    args.warmup_count = int(round(args.warmup * args.rate))
    args.count = args.warmup_count + int(round(args.duration * args.rate))
    return orchestrate(args)


if __name__ == "__main__":
    sys.exit(main())
