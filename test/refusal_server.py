"""A fork server for the robustness tests: loads each file in a child process of its own, with a deadline.

    python test/refusal_server.py      # then one JSON request per line on stdin, one JSON answer per line on stdout
    Server(env, cwd).ask(tool=..., ...)  # the same from a test

The server imports the package (and sympy, MuJoCo, the bag tools) once; each request forks a child that runs one
entry point — `robot_dynamics.load_model`, `process`'s node setup for a params file, a `robot-dynamics` command line
or the node's — with its stdout and stderr (file descriptors 1 and 2, so that C code's output is caught too) in
files. A child still running after the deadline is killed and reported as hung: hang detection, not a timing
measurement.

Request: {"tool": "library" | "params" | "cli" | "node", "path": FILE, "argv": [...], "deadline": seconds}; "cli" runs
`robot-dynamics ARGV` (robot_dynamics.cli.main), "node" `inverse_dynamics_node ARGV` (robot_dynamics.ros.node.main).
Answer: {"code": exit code or null, "hung": bool, "stdout": text, "stderr": text}.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

POLL = 0.005  # s between checks on a child
DEADLINE = 10.0  # s: a child still running by then counts as a hang


class Server:
    """The tests' side: the server as a subprocess (environment `env`, working directory `cwd`); one request, one
    answer."""

    def __init__(self, env: dict[str, str] | None, cwd: Path) -> None:
        self.process = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve())],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
            cwd=cwd,
        )
        assert self.process.stdout is not None
        assert json.loads(self.process.stdout.readline()) == {"ready": True}

    def ask(self, **request: Any) -> dict[str, Any]:
        assert self.process.stdin is not None and self.process.stdout is not None
        self.process.stdin.write(json.dumps({"deadline": DEADLINE, **request}) + "\n")
        self.process.stdin.flush()
        return json.loads(self.process.stdout.readline())

    def close(self) -> None:
        if self.process.stdin is not None:
            self.process.stdin.close()
        self.process.wait(timeout=30)


def preload() -> None:
    """What the children would otherwise each import (a fork shares it)."""
    import robot_dynamics
    import robot_dynamics.bags.process
    import robot_dynamics.cli
    import robot_dynamics.demo

    for optional in ("robot_dynamics.symbolic", "mujoco", "robot_dynamics.sim.session", "robot_dynamics.ros.node"):
        try:
            __import__(optional)
        except ImportError:
            pass
    robot_dynamics.load_model(robot_dynamics.default_model_path())  # numba's kernels, compiled or cached, once


def run_child(request: dict) -> int:
    """The request's entry point in this (child) process: its exit code."""
    from robot_dynamics import ModelError

    tool = request["tool"]
    try:
        if tool == "library":
            from robot_dynamics import load_model

            print(f"loaded: {load_model(request['path']).describe()}")
            return 0
        if tool == "params":
            from robot_dynamics.bags.node_setup import NodeOptions, node_setup

            setup = node_setup(NodeOptions(params=Path(request["path"])))
            print(f"loaded: {setup.pipeline.model.describe()}")
            return 0
        if tool == "node":
            from robot_dynamics.ros.node import main as node_main

            return int(node_main(["inverse_dynamics_node", *request["argv"]]) or 0)
        from robot_dynamics.cli import main

        return int(main(request["argv"]) or 0)
    except ModelError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1
    except BaseException:  # a traceback is what the tests look for
        traceback.print_exc()
        return 1


def serve_one(request: dict) -> dict:
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        pid = os.fork()
        if pid == 0:  # the child: never returns
            code = 1
            try:
                os.dup2(out.fileno(), 1)
                os.dup2(err.fileno(), 2)
                code = run_child(request)
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(code)
        deadline = time.monotonic() + float(request.get("deadline", DEADLINE))
        status = None
        while status is None:
            done, raw = os.waitpid(pid, os.WNOHANG)
            if done:
                status = raw
            elif time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                break
            else:
                time.sleep(POLL)
        out.seek(0)
        err.seek(0)
        return {
            "code": None if status is None else os.waitstatus_to_exitcode(status),
            "hung": status is None,
            "stdout": out.read().decode(errors="replace"),
            "stderr": err.read().decode(errors="replace"),
        }


def main() -> int:
    preload()
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        if line.strip():
            print(json.dumps(serve_one(json.loads(line))), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
