"""The node's and `process`'s output messages, byte for byte, against a reference recorded before the refactor.

The references (`golden/outputs-*.json.gz`) were recorded by this module with `RECORD_GOLDEN=1` on the code as it
was before the feedforward pipeline moved out of the ROS layer. Both robots, every acceleration source, with and
without friction, wrench and payload: the same input stream (joints shuffled, an extra joint, a NaN message, a
stamp that goes back) goes to a node process over DDS and, as a bag, through `robot-dynamics process`; every output
topic's messages must be exactly the recorded ones, every field bit for bit (compared as CDR with zero padding).
Only the external interfaces are used (the executable, its parameters file, the topics, the CLI), so the test
survives any change inside.

numpy's last bits depend on the CPU (OpenBLAS picks its kernels per CPU, numpy its SIMD loops), so the model's
tables, and with them the outputs, differ in the last bits between machines: the code of the first recording
(2026-12-16, an Intel Xeon) gave other bits on an AMD EPYC. Hence one recording per machine kind, each made with
that same code, and named by `numerics_fingerprint()`: a hash of numpy results that change with those choices.
The outputs must equal a recording bit for bit. On a machine whose fingerprint has no recording, they must still
equal one within round-off (`ROUND_OFF`), with a warning saying so.

To record this machine's numerics, or after an intentional change of output (then delete the others):
`RECORD_GOLDEN=1 ./dev test test/test_golden.py`.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import os
import platform
import subprocess
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from bagutil import (
    PANDA_JOINTS,
    TWO_LINK,
    TWO_LINK_JOINTS,
    State,
    cli_command,
    jointstate_cdr,
    read_topic,
    topics_of,
    typestore,
    write_bag,
)
from conftest_ros import ros_context, ros_env  # noqa: F401 (fixtures)

GOLDEN = Path(__file__).parent / "golden"
RECORD = os.environ.get("RECORD_GOLDEN") == "1"
PANDA_URI = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
NS = 1_000_000_000
T0 = 1_700_000_000 * NS
QUANTITIES = ("effort_commands", "torques", "inertia", "coriolis", "gravity", "friction", "external", "mass_matrix")
SOURCES = ("message", "differentiate", "zero")
REJECT_WAIT = 0.3  # s to wait for an answer that a rejected input never gets (hang detection only)
# The two recordings differ by at most 7.7e-16 times the largest |value| of the field (at least 1); a machine without
# a recording passes within ROUND_OFF of one: |a − b| ≤ ROUND_OFF · max(1, max |b|) in each field of each message.
ROUND_OFF = 1e-14


def configurations() -> dict[str, dict[str, Any]]:
    """Key → the node's parameters for that case."""
    out = {}
    for robot in ("two_link", "panda"):
        for source in SOURCES:
            for loaded in (False, True):
                if robot == "two_link":
                    params: dict[str, Any] = {"model_file": str(TWO_LINK)}
                else:
                    params = {
                        "model_file": PANDA_URI,
                        "base_link": "panda_link0",
                        "tip_link": "panda_hand",
                        "joints": PANDA_JOINTS[::-1],
                    }
                params.update(acceleration_source=source, publish_mass_matrix=True, clamp_to_effort_limits=True)
                params["max_input_delay"] = 0.0  # the stream's stamps are a clock of its own, not the node's
                params["differentiation.cutoff_frequency"] = 20.0
                if loaded:
                    n = 2 if robot == "two_link" else 7
                    params.update(
                        {
                            "friction.viscous": [0.1 + 0.05 * k for k in range(n)],
                            "friction.coulomb": [0.5],
                            "friction.smoothing": 0.01,
                            "wrench.force": [1.0, -2.0, 3.0],
                            "wrench.torque": [0.1, 0.2, -0.3],
                            "wrench.frame": "base" if robot == "two_link" else "tip",
                            "payload.mass": 1.2,
                            "payload.com": [0.01, 0.0, 0.05],
                            "payload.inertia": [2e-3, 0.0, 1e-4, 3e-3, 0.0, 1e-3],
                        }
                    )
                out[f"{robot}_{source}_{'loaded' if loaded else 'plain'}"] = params
    return out


def stream(robot: str) -> list[State]:
    """60 inputs at 100 Hz: two name layouts with an extra joint, one NaN message, one stamp that goes back."""
    from robot_dynamics.trajectory import SineTrajectory

    names = TWO_LINK_JOINTS if robot == "two_link" else PANDA_JOINTS
    n, count = len(names), 60
    rng = np.random.default_rng(11 if robot == "two_link" else 12)
    t = np.arange(count) / 100.0
    q, qd, qdd = SineTrajectory.default(n).at(t)
    q = q + 1e-3 * rng.standard_normal(q.shape)
    qd = qd + 1e-3 * rng.standard_normal(qd.shape)
    qdd = 3.0 * qdd  # large enough that the Panda's wrist joints reach their effort limits now and then
    states = []
    for i in range(count):
        all_names = [*names, "conveyor"]
        values = [np.append(q[i], 0.5), np.append(qd[i], -1.0), np.append(qdd[i], 2.0)]
        perm = np.arange(n + 1) if i < 30 else rng.permutation(n + 1)
        stamp = T0 + i * NS // 100
        if i == 40:
            stamp = T0 + 38 * NS // 100 + NS // 200  # before message 39's stamp
        if i == 20:
            values[0][1] = np.nan
        states.append(
            State(
                stamp,
                [all_names[k] for k in perm],
                *[v[perm] for v in values],
                frame_id="base" if i % 2 else "",
                log_ns=T0 + i * NS // 100,
            )
        )  # bag order = send order
    return states


def canonical(quantity: str, data: bytes) -> list:
    """A message's content, every float as its 8 bytes in hex: bit for bit, whatever the padding bytes held
    (rclpy's serializer leaves them as its buffer was, so raw bytes are not comparable)."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    def bits(values: Any) -> str:
        return np.asarray(values, dtype=np.float64).tobytes().hex()

    if quantity in ("effort_commands", "mass_matrix"):
        m = deserialize_message(bytes(data), Float64MultiArray)
        dims = [[d.label, d.size, d.stride] for d in m.layout.dim]
        return [dims, m.layout.data_offset, bits(m.data)]
    m = deserialize_message(bytes(data), JointState)
    stamp = [m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id]
    return [stamp, list(m.name), bits(m.position), bits(m.velocity), bits(m.effort)]


def robot_of(key: str) -> str:
    return "panda" if key.startswith("panda") else "two_link"


def ping(robot: str) -> State:
    """A state at rest before the stream, its stamp 1 s before the first: what the node sees first."""
    names = TWO_LINK_JOINTS if robot == "two_link" else PANDA_JOINTS
    zeros = [0.0] * len(names)
    return State(T0 - NS, names, zeros, zeros, zeros)


def params_file(path: Path, params: dict[str, Any]) -> Path:
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}))
    return path


# ---------------------------------------------------------------------------------------------- the node
def node_outputs(ros_env: Any, ros_context: Any, tmp_path: Path, configs: dict[str, dict[str, Any]]) -> dict:
    """Every config's node (one process each, in its own namespace), fed its robot's stream over DDS."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    node = Node(f"golden_probe_{os.getpid()}", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    processes, publishers, boxes, subs = {}, {}, {}, {}
    try:
        for key, params in configs.items():
            processes[key] = ros_env.node(
                f"golden_{key}",
                ["--params-file", str(params_file(tmp_path / f"{key}.yaml", params)), "-r", f"__ns:=/{key}"],
            ).start()
        for key in configs:
            publishers[key] = node.create_publisher(JointState, f"/{key}/joint_states", 10)
            boxes[key] = {q: [] for q in QUANTITIES}
            for q in QUANTITIES:
                topic = f"/{key}/effort_commands" if q == "effort_commands" else f"/{key}/inverse_dynamics/{q}"
                kind = Float64MultiArray if q in ("effort_commands", "mass_matrix") else JointState
                subs[key, q] = node.create_subscription(kind, topic, boxes[key][q].append, 1000, raw=True)

        def spin_until(done: Any, timeout: float, what: str) -> bool:
            end = time.monotonic() + timeout
            while not done():
                for key, process in processes.items():
                    if not process.running():
                        raise AssertionError(f"node {key} exited:\n{process.output()[-3000:]}")
                if time.monotonic() > end:
                    if what:
                        raise AssertionError(f"timed out waiting for {what}")
                    return False
                executor.spin_once(timeout_sec=0.01)
            return True

        def loaded(key: str) -> bool:
            return "loaded" in key

        def matched(key: str) -> bool:
            wanted = [q for q in QUANTITIES if loaded(key) or q not in ("friction", "external")]
            return publishers[key].get_subscription_count() > 0 and all(
                subs[key, q].get_publisher_count() for q in wanted
            )

        spin_until(lambda: all(matched(k) for k in configs), 60.0, "every node's topics")
        ts = typestore()
        # One ping per node (the bag starts with it too); sent again only if its answer never came.
        for key in configs:
            raw = jointstate_cdr(ts, ping(robot_of(key)))
            for _ in range(10):
                publishers[key].publish(raw)
                if spin_until(lambda k=key: bool(boxes[k]["effort_commands"]), 2.0, ""):
                    break
            else:
                raise AssertionError(f"node {key} does not answer:\n{processes[key].output()[-3000:]}")
        spin_until(lambda: False, 0.5, "")  # late duplicates of the pings drain
        for box in boxes.values():
            for messages in box.values():
                messages.clear()
        streams = {robot: [jointstate_cdr(ts, s) for s in stream(robot)] for robot in ("two_link", "panda")}
        for i in range(60):
            before = {k: len(boxes[k]["effort_commands"]) for k in configs}
            for key in configs:
                publishers[key].publish(streams[robot_of(key)][i])
            spin_until(lambda: all(len(boxes[k]["effort_commands"]) > before[k] for k in configs), REJECT_WAIT, "")  # noqa: B023 - called in this iteration
        spin_until(lambda: False, 1.0, "")
        return {key: {q: [canonical(q, m) for m in box[q]] for q in QUANTITIES if box[q]} for key, box in boxes.items()}
    finally:
        for process in processes.values():
            process.stop()
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()


# ---------------------------------------------------------------------------------------------- process
def process_outputs(tmp_path: Path, configs: dict[str, dict[str, Any]], env: dict[str, str]) -> dict:
    """`robot-dynamics process` on each config's stream as a bag, two at a time."""
    bags = {
        robot: write_bag(tmp_path / f"in_{robot}", [ping(robot), *stream(robot)]) for robot in ("two_link", "panda")
    }
    results: dict[str, dict[str, list]] = {}
    keys = list(configs)
    for start in range(0, len(keys), 2):
        running = []
        for key in keys[start : start + 2]:
            robot = robot_of(key)
            params = params_file(tmp_path / f"process_{key}.yaml", configs[key])
            out = tmp_path / f"out_{key}"
            args = cli_command("process", str(bags[robot]), "--params", str(params), "-o", str(out))
            running.append(
                (key, out, subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
            )
        for key, out, proc in running:
            text, _ = proc.communicate(timeout=300)
            assert proc.returncode == 0, f"process {key}: {text}"
            results[key] = {}
            present = topics_of(out)
            for q in QUANTITIES:
                topic = "/effort_commands" if q == "effort_commands" else f"/inverse_dynamics/{q}"
                if topic in present:
                    results[key][q] = [[t, canonical(q, d)] for t, d in read_topic(out, topic)]
    return results


# ---------------------------------------------------------------------------------------------- the test
def test_node_and_process_outputs_are_the_recorded_ones_byte_for_byte(ros_env, ros_context, tmp_path):
    configs = configurations()
    recorded = {
        "node": node_outputs(ros_env, ros_context, tmp_path, configs),
        "process": process_outputs(tmp_path, configs, ros_env.env),
    }
    for key in configs:  # the node and process agree with each other: same messages kept, same bytes
        node, offline = recorded["node"][key], recorded["process"][key]
        assert sorted(node) == sorted(offline), key
        for q in node:
            assert node[q] == [d for _, d in offline[q][1:]], f"{key} {q}: node and process differ"  # [0]: the ping
    if RECORD:
        path = record(recorded)
        pytest.skip(f"recorded {path} (RECORD_GOLDEN=1): nothing compared")
    recordings = {path.name: load(path) for path in sorted(GOLDEN.glob("outputs-*.json.gz"))}
    assert recordings, f"no recording in {GOLDEN}"
    found = {name: differences(recorded, r["outputs"]) for name, r in recordings.items()}
    if any(not d for d in found.values()):
        return  # bit for bit
    mine = numerics_fingerprint()
    for name, r in recordings.items():
        assert r["fingerprint"] != mine, f"{name}, recorded on this machine's numerics: {found[name][:5]}"
    near = {name: differences(recorded, r["outputs"], ROUND_OFF) for name, r in recordings.items()}
    closest = min(near, key=lambda name: len(near[name]))
    assert not near[closest], f"not within round-off of any recording; {closest}: {near[closest][:5]}"
    warnings.warn(
        f"test_golden: no recording for this machine's numerics ({mine}); the outputs are within round-off of "
        f"{closest}, not bit for bit (RECORD_GOLDEN=1 on the recorded code makes one)",
        stacklevel=1,
    )


def differences(recorded: dict, golden: dict, round_off: float = 0.0) -> list[str]:
    """Where `recorded` differs from `golden`: every field equal, floats bit for bit or, given round_off, within
    round_off · max(1, the field's largest |value|)."""
    out = []
    for side in ("node", "process"):
        if sorted(recorded[side]) != sorted(golden[side]):
            return [f"{side}: other configurations"]
        for key in golden[side]:
            if sorted(recorded[side][key]) != sorted(golden[side][key]):
                out.append(f"{side} {key}: other topics")
                continue
            for q, messages in golden[side][key].items():
                got = recorded[side][key][q]
                if len(got) != len(messages):
                    out.append(f"{side} {key} {q}: {len(got)} messages, recorded {len(messages)}")
                    continue
                different = [i for i, (a, b) in enumerate(zip(got, messages)) if not same(a, b, round_off)]
                if different:
                    out.append(f"{side} {key} {q}: messages {different[:5]} differ from the recording")
    return out


def same(a: Any, b: Any, round_off: float) -> bool:
    """Two canonical messages (or parts) equal; their float fields (hex strings) within round_off (see differences)."""
    if a == b or round_off == 0.0:
        return a == b
    if isinstance(a, str) and isinstance(b, str) and len(a) == len(b) and len(a) % 16 == 0:
        try:
            x, y = np.frombuffer(bytes.fromhex(a)), np.frombuffer(bytes.fromhex(b))
        except ValueError:  # a name, not an array of floats
            return False
        scale = max(1.0, float(np.max(np.abs(y), initial=0.0)))
        return bool(np.all(np.abs(x - y) <= round_off * scale))
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return all(same(u, v, round_off) for u, v in zip(a, b))
    return False


def numerics_fingerprint() -> str:
    """A hash of numpy results whose last bits depend on the CPU's kernels: BLAS products, LAPACK, the SIMD
    transcendental functions. Machines with one fingerprint give the model's tables the same bits."""
    rng = np.random.default_rng(2026)
    h = hashlib.sha256()
    for size in (1, 3, 7, 16, 64):
        x = rng.uniform(-4.0, 4.0, size)
        for f in (np.sin, np.cos, np.tan, np.exp, np.arctan):
            h.update(f(x).tobytes())
        h.update(np.arctan2(x, x[::-1]).tobytes())
    for n in (3, 4, 6, 7):
        a, b = rng.standard_normal((n, n)), rng.standard_normal((n, n))
        for r in (a @ b, a @ b.T, a @ b[:, 0], a[0] @ b[0], np.linalg.eigvalsh(a + a.T), np.linalg.inv(a)):
            h.update(r.tobytes())
    return h.hexdigest()[:16]


def record(outputs: dict) -> Path:
    """Write this machine's recording (outputs-<fingerprint>.json.gz), with what it was recorded on."""
    fingerprint = numerics_fingerprint()
    cpu = next((line.split(":", 1)[1].strip() for line in _cpuinfo() if line.startswith("model name")), "")
    path = GOLDEN / f"outputs-{fingerprint}.json.gz"
    GOLDEN.mkdir(exist_ok=True)
    machine = f"{platform.machine()} {cpu}, numpy {np.__version__}"
    with gzip.open(path, "wt") as f:
        json.dump({"fingerprint": fingerprint, "machine": machine, "outputs": outputs}, f, sort_keys=True)
    return path


def _cpuinfo() -> list[str]:
    try:
        return Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return []


def load(path: Path) -> dict:
    with gzip.open(path, "rt") as f:
        return json.load(f)


def test_the_comparison_sees_one_bit_and_allows_round_off_only_where_asked():
    values = np.array([1.5, -2.25, 1e-3])
    one_ulp = np.nextafter(values, np.inf)
    message = [[1, 2, "base"], ["j1", "j2", "j3"], values.tobytes().hex()]
    moved = [[1, 2, "base"], ["j1", "j2", "j3"], one_ulp.tobytes().hex()]
    renamed = [[1, 2, "base"], ["j1", "j2", "j4"], values.tobytes().hex()]
    far = [[1, 2, "base"], ["j1", "j2", "j3"], (values + 1e-9).tobytes().hex()]
    golden = {"node": {"k": {"torques": [message]}}, "process": {"k": {"torques": [[0, message]]}}}

    def run(m: list, round_off: float = 0.0) -> list[str]:
        return differences(
            {"node": {"k": {"torques": [m]}}, "process": {"k": {"torques": [[0, m]]}}}, golden, round_off
        )

    assert run(message) == []
    assert run(moved) == [
        "node k torques: messages [0] differ from the recording",
        "process k torques: messages [0] differ from the recording",
    ]
    assert run(moved, ROUND_OFF) == []
    assert len(run(renamed, ROUND_OFF)) == 2 and len(run(far, ROUND_OFF)) == 2
    assert numerics_fingerprint() == numerics_fingerprint()
