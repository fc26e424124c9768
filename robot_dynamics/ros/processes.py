"""An isolated ROS 2 environment and node subprocesses: for the demo, the benchmark and the tests.

Isolation: discovery stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and each run leases its own
ROS_DOMAIN_ID — an flock on /tmp/robot_dynamics-ros-domain-<id>.lock, held as long as the lease, so concurrent runs
(two pytest sessions, a demo beside a benchmark) never share a domain. Processes are stopped by their own pid, with
SIGINT first (as Ctrl-C and `ros2 launch` do), then SIGTERM, then SIGKILL, so nothing outlives its owner.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

DOMAIN_RANGE = range(1, 101)  # ROS_DOMAIN_IDs a lease may take (0, the default, is left to real systems)
LOCK_DIR = Path(tempfile.gettempdir())
EXECUTABLE = "inverse_dynamics_node"


class DomainLease:
    """Holds one ROS_DOMAIN_ID for this process; the first free one from a pid-derived start."""

    def __init__(self, start: int | None = None) -> None:
        self.domain_id: int | None = None
        self._file: IO[str] | None = None
        self._start = os.getpid() if start is None else start

    def acquire(self) -> int:
        n = len(DOMAIN_RANGE)
        for i in range(n):
            domain = DOMAIN_RANGE[(self._start + i) % n]
            f = open(LOCK_DIR / f"robot_dynamics-ros-domain-{domain}.lock", "a+")
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                f.close()
                continue
            f.seek(0)
            f.truncate()
            f.write(f"{os.getpid()}\n")
            f.flush()
            self._file, self.domain_id = f, domain
            return domain
        raise RuntimeError(
            f"every ROS_DOMAIN_ID in {DOMAIN_RANGE.start}..{DOMAIN_RANGE.stop - 1} is leased by another run"
        )

    def release(self) -> None:
        if self._file is not None:
            fcntl.flock(self._file, fcntl.LOCK_UN)
            self._file.close()
            self._file = None

    def __enter__(self) -> DomainLease:
        self.acquire()
        return self

    def __exit__(self, *_exc: object) -> None:
        self.release()


def ament_prefixes() -> list[str]:
    """This interpreter's prefix (share/ament_index of the installed wheels) and, if present, the cmeel prefix
    of the example-robot-data wheel (share/example-robot-data): what package:// URIs resolve through in a venv."""
    prefixes = [sys.prefix]
    for site in sys.path:
        cmeel = Path(site) / "cmeel.prefix"
        if (cmeel / "share" / "ament_index").is_dir():
            prefixes.append(str(cmeel))
            break
    return prefixes


# With discovery kept on localhost, a participant that starts learns of the ones already running from their
# periodic announcements — every 3 s by Fast DDS's default — so a new node's first message often waits 1-4 s for
# discovery alone. Our own short-lived runs (demo, tests, benchmark) announce every 0.2 s instead.
FAST_ANNOUNCEMENTS_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="robot_dynamics_fast_announcements" is_default_profile="true">
    <rtps><builtin><discovery_config>
      <leaseAnnouncement><sec>0</sec><nanosec>200000000</nanosec></leaseAnnouncement>
    </discovery_config></builtin></rtps>
  </participant>
</profiles>
"""
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
ENVIRONMENT_KEYS = (
    "ROS_DOMAIN_ID",
    "ROS_AUTOMATIC_DISCOVERY_RANGE",
    "ROS_LOG_DIR",
    "ROS_HOME",
    "AMENT_PREFIX_PATH",
    *PROFILE_VARIABLES,
)


def ros_environment(
    domain_id: int, log_dir: str | Path, base: Mapping[str, str] | None = None, *, fast_discovery: bool = False
) -> dict[str, str]:
    """An environment for rclpy processes on this machine only, in `domain_id`, logging under `log_dir`.

    `fast_discovery`: Fast DDS participants announce every 0.2 s (an XML profile written to `log_dir`), unless the
    environment already names a profile of its own, which is then left alone.
    """
    env = dict(os.environ if base is None else base)
    if fast_discovery and not any(env.get(v) for v in PROFILE_VARIABLES):
        Path(log_dir).mkdir(parents=True, exist_ok=True)
        profile = Path(log_dir) / "fastdds_fast_announcements.xml"
        profile.write_text(FAST_ANNOUNCEMENTS_PROFILE)
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    existing = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes = existing + [p for p in ament_prefixes() if p not in existing]
    env.update(
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_LOG_DIR=str(log_dir),
        ROS_HOME=str(log_dir),
        AMENT_PREFIX_PATH=os.pathsep.join(prefixes),
        PYTHONUNBUFFERED="1",
    )
    env.pop("ROS_STATIC_PEERS", None)  # peers elsewhere would defeat LOCALHOST
    return env


def node_executable() -> list[str]:
    """The console script next to this interpreter, else `python -m robot_dynamics.ros.executable` (same code)."""
    script = Path(sys.executable).parent / EXECUTABLE
    if script.is_file():
        return [str(script)]
    found = shutil.which(EXECUTABLE)
    return [found] if found else [sys.executable, "-m", "robot_dynamics.ros.executable"]


@dataclass
class ManagedProcess:
    """A subprocess with its output in a log file, stopped by pid; use as a context manager."""

    args: Sequence[str]
    env: Mapping[str, str]
    log_path: Path
    process: subprocess.Popen[bytes] | None = None
    started_at: float = 0.0  # time.monotonic() at start
    _log: IO[bytes] | None = field(default=None, repr=False)

    def start(self) -> ManagedProcess:
        self._log = open(self.log_path, "wb")
        self.started_at = time.monotonic()
        self.process = subprocess.Popen(
            list(self.args), env=dict(self.env), stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL
        )
        return self

    @property
    def pid(self) -> int:
        assert self.process is not None
        return self.process.pid

    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def output(self) -> str:
        if self._log is not None:
            self._log.flush()
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""

    def signal_and_wait(self, sig: int = signal.SIGINT, timeout: float = 5.0) -> tuple[int | None, float]:
        """Send `sig`, wait up to `timeout` s: (exit code or None if still running, seconds it took)."""
        assert self.process is not None
        if self.process.poll() is not None:
            return self.process.returncode, 0.0
        t0 = time.monotonic()
        self.process.send_signal(sig)
        try:
            code = self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None, time.monotonic() - t0
        return code, time.monotonic() - t0

    def stop(self, timeout: float = 3.0) -> int | None:
        """SIGINT, then SIGTERM, then SIGKILL: the exit code of whichever ended it."""
        if self.process is None:
            return None
        code = None
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            code, _ = self.signal_and_wait(sig, timeout)
            if code is not None:
                break
        if self._log is not None:
            self._log.close()
            self._log = None
        return code

    def __enter__(self) -> ManagedProcess:
        return self.start() if self.process is None else self

    def __exit__(self, *_exc: object) -> None:
        self.stop()


def node_process(
    ros_args: Sequence[str],
    env: Mapping[str, str],
    log_path: Path,
    *,
    extra_args: Sequence[str] = (),
) -> ManagedProcess:
    """The inverse_dynamics node as a user starts it: `inverse_dynamics_node [args] --ros-args ...` (not started)."""
    return ManagedProcess([*node_executable(), *extra_args, "--ros-args", *ros_args], env, log_path)


@dataclass
class LocalRos:
    """The ROS environment of one run of a tool that starts its own nodes (the demo, the simulation): a domain on
    this machine only, logs in one folder, fast discovery, applied to this process too (its own rclpy)."""

    domain_id: int
    env: dict[str, str]
    log_dir: Path


@contextmanager
def local_ros(domain_id: int | None, prefix: str) -> Iterator[LocalRos]:
    """`domain_id`, else ROS_DOMAIN_ID, else a leased domain; logs under ROS_LOG_DIR, else a new folder named with
    `prefix`. This process's environment is put back, and the lease released, on leaving."""
    lease = DomainLease()
    domain = domain_id
    if domain is None and os.environ.get("ROS_DOMAIN_ID"):
        domain = int(os.environ["ROS_DOMAIN_ID"])
    if domain is None:
        domain = lease.acquire()
    log_dir = Path(os.environ.get("ROS_LOG_DIR") or tempfile.mkdtemp(prefix=prefix))
    log_dir.mkdir(parents=True, exist_ok=True)
    env = ros_environment(domain, log_dir, fast_discovery=True)  # nodes found in ~0.2 s instead of up to 3 s
    saved = {k: os.environ.get(k) for k in ENVIRONMENT_KEYS}
    os.environ.update({k: env[k] for k in ENVIRONMENT_KEYS if k in env})
    try:
        yield LocalRos(domain, env, log_dir)
    finally:
        lease.release()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
