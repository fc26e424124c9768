"""Benchmark of `robot-dynamics process` on a generated bag of 7-DoF JointStates (the Franka Panda), in one run.

    python bench/process.py                      # 100 000 messages, mcap and sqlite3
    python bench/process.py --messages 20000 --storage mcap --repeat 1

For each input storage format it prints the time to only read and decode the bag (the same reading code as
`process`, up to the model), the time to process it (read, decode, validate, the model, encode, write the output
bag — mcap, the default — with the node's five topics), their ratio, and messages per second end to end; for a
sqlite3 input also one run with sqlite3 output. Targets: ≥ 100 000 messages/s end to end,
and processing ≤ 1.5× the bare read. For comparison it also times rosbags' own reader with the same decode (an
mcap input is read a chunk at a time by the bare read and by `process`, not through rosbags' reader). Runs are
interleaved and the medians reported, because the machine is shared and noisy (a ratio is the median of each
back-to-back pair's ratio); a warm-up run first loads numba's compiled code. The last line times the command
line itself once, interpreter start-up and imports included.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from machine import PANDA_URDF, describe, robots_dir  # bench/machine.py: python puts the script's folder on sys.path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from robot_dynamics.bags.bagfile import BagWriter  # noqa: E402
from robot_dynamics.bags.node_setup import NodeOptions  # noqa: E402
from robot_dynamics.bags.process import ProcessOptions, process  # noqa: E402
from robot_dynamics.bags.reading import BATCH_SIZE, read_and_decode  # noqa: E402
from robot_dynamics.cdr.decode import decode_jointstates  # noqa: E402
from robot_dynamics.cdr.encode import jointstates  # noqa: E402
from robot_dynamics.trajectory import SineTrajectory  # noqa: E402

TARGET_RATE = 100_000.0
TARGET_RATIO = 1.5
RATE_HZ = 1000.0
JOINTS = [f"panda_joint{k}" for k in range(1, 8)]


def panda_urdf() -> Path:
    """The Panda of the example-robot-data wheel (a bench/test dependency; bench/machine.py finds it)."""
    found = robots_dir()
    if found is None:
        sys.exit("bench/process.py: the example-robot-data wheel (panda.urdf) is not installed in this environment")
    return found / PANDA_URDF


def generate_bag(path: Path, messages: int, storage: str) -> None:
    """A smooth 1 kHz trajectory, effort = q̈ (acceleration_source message), written in blocks."""
    trajectory = SineTrajectory.default(len(JOINTS))
    block = 20_000
    with BagWriter(path, storage) as writer:
        connection = writer.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        for start in range(0, messages, block):
            t = np.arange(start, min(start + block, messages)) / RATE_HZ
            q, qd, qdd = trajectory.at(t)
            stamps = 1_700_000_000_000_000_000 + np.round(t * 1e9).astype(np.int64)
            rows = jointstates(stamps, JOINTS, position=q, velocity=qd, effort=qdd).rows()
            writer.write_block([connection], stamps, [rows])


def time_read(bag: Path) -> float:
    t0 = time.perf_counter()
    read_and_decode(bag)
    return time.perf_counter() - t0


def time_rosbags_read(bag: Path) -> float:
    """rosbags' own reader (a generator step per message) and the same decode: what reading costs without the bulk
    path, for comparison."""
    from rosbags.rosbag2 import Reader

    t0 = time.perf_counter()
    with Reader(bag) as reader:
        connections = [c for c in reader.connections if c.topic == "/joint_states"]
        datas = [data for _, _, data in reader.messages(connections=connections)]
    for start in range(0, len(datas), BATCH_SIZE):
        decode_jointstates(datas[start : start + BATCH_SIZE])
    return time.perf_counter() - t0


def time_process(bag: Path, out: Path, node: NodeOptions, storage: str = "mcap") -> tuple[float, str]:
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    with open(os.devnull, "w") as quiet:
        report = process(ProcessOptions(bag=bag, output=out, progress=False, storage=storage), node, stream=quiet)
    return time.perf_counter() - t0, report.write_mode


def bench_storage(work: Path, storage: str, messages: int, repeat: int, node: NodeOptions) -> bool:
    bag = work / f"input_{storage}"
    t0 = time.perf_counter()
    generate_bag(bag, messages, storage)
    size = sum(f.stat().st_size for f in bag.iterdir()) / 2**20
    print(f"\n[{storage}] generated {messages} messages ({size:.1f} MiB) in {time.perf_counter() - t0:.2f} s")
    warm = work / f"warm_{storage}"
    generate_bag(warm, 2000, storage)
    time_process(warm, work / f"warm_out_{storage}", node)  # numba's cache, imports, the model's derived arrays
    reads, procs, rosbags_reads = [], [], []
    writer = ""
    for _ in range(repeat):
        reads.append(time_read(bag))
        seconds, writer = time_process(bag, work / f"output_{storage}", node)
        procs.append(seconds)
        rosbags_reads.append(time_rosbags_read(bag))
    read, proc = statistics.median(reads), statistics.median(procs)
    # The load on a shared machine drifts: the ratio is the median of each back-to-back pair's ratio.
    rate, ratio = messages / proc, statistics.median(p / r for p, r in zip(procs, reads))
    print(
        f"[{storage}] read + decode only : {read:6.3f} s  ({messages / read:,.0f} msg/s)   "
        f"runs: {', '.join(f'{x:.3f}' for x in reads)}"
    )
    print(
        f"[{storage}] process            : {proc:6.3f} s  ({rate:,.0f} msg/s)   "
        f"runs: {', '.join(f'{x:.3f}' for x in procs)}  [writer: {writer}]"
    )
    ok_rate, ok_ratio = rate >= TARGET_RATE, ratio <= TARGET_RATIO
    print(
        f"[{storage}] process / read     : {ratio:6.2f}x (median of the pairs)   "
        f"targets: ≥ {TARGET_RATE:,.0f} msg/s {'met' if ok_rate else 'MISSED'}, "
        f"≤ {TARGET_RATIO}x {'met' if ok_ratio else 'MISSED'}"
    )
    rosbags_read = statistics.median(rosbags_reads)
    print(
        f"[{storage}] for comparison, rosbags' own reader + decode: {rosbags_read:6.3f} s "
        f"({messages / rosbags_read:,.0f} msg/s); process / that: "
        f"{statistics.median(p / r for p, r in zip(procs, rosbags_reads)):.2f}x"
    )
    if storage == "sqlite3":  # for comparison: the output in sqlite3 too (each message one INSERT into an index)
        seconds, writer = time_process(bag, work / "output_sqlite3_sqlite3", node, "sqlite3")
        print(
            f"[{storage}] process, -s sqlite3 output: {seconds:6.3f} s  "
            f"({messages / seconds:,.0f} msg/s, one run)  [writer: {writer}]"
        )
    return ok_rate and ok_ratio


def time_command_line(work: Path, storage: str, panda: Path) -> None:
    bag, out = work / f"input_{storage}", work / f"cli_{storage}"
    t0 = time.perf_counter()
    subprocess.run(
        [
            sys.executable,
            "-m",
            "robot_dynamics",
            "process",
            str(bag),
            "--model",
            str(panda),
            "--tip-link",
            "panda_hand",
            "-o",
            str(out),
            "--no-progress",
        ],
        check=True,
        stdout=subprocess.DEVNULL,
        cwd=ROOT,
    )
    print(f"[{storage}] `robot-dynamics process` command, start-up included: {time.perf_counter() - t0:.2f} s")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--messages", type=int, default=100_000)
    parser.add_argument("--storage", choices=("mcap", "sqlite3", "both"), default="both")
    parser.add_argument("--repeat", type=int, default=3, help="interleaved runs of each; medians are reported")
    parser.add_argument("--keep", metavar="DIR", help="work in DIR and keep the bags (default: a temporary directory)")
    args = parser.parse_args()
    import numba

    panda = panda_urdf()
    node = NodeOptions(model=str(panda), parameters={"tip_link": "panda_hand"})
    print(
        f"bench/process.py: {args.messages} JointStates of the 7-DoF Panda (panda_hand tip), "
        "acceleration_source message, "
        f"clamping on; output: effort_commands, torques, inertia, coriolis, gravity"
    )
    print(
        f"machine: {describe()}; numpy {np.__version__}, numba {numba.__version__} ({numba.get_num_threads()} threads)"
    )
    storages = ("mcap", "sqlite3") if args.storage == "both" else (args.storage,)
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_process_"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        ok = [bench_storage(work, s, args.messages, args.repeat, node) for s in storages]
        time_command_line(work, storages[0], panda)
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    return 0 if all(ok) else 1


if __name__ == "__main__":
    sys.exit(main())
