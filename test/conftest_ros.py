"""Fixtures and helpers for tests over real DDS: an isolated ROS domain per run, a test-side rclpy node.

Import the fixtures into a test module (`from conftest_ros import ros_env, ros_context, probe  # noqa: F401`).
Every run leases its own ROS_DOMAIN_ID (robot_dynamics.ros.processes.DomainLease: a pid-derived start, an flock so
concurrent runs never share one) and keeps discovery on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST);
the node processes and this process's rclpy context see the same environment. Waits are for events, with generous
deadlines that only catch hangs; nothing here measures time.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from robot_dynamics.ros.processes import ENVIRONMENT_KEYS, DomainLease, ManagedProcess, node_process, ros_environment

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "config"
DEADLINE = 30.0  # s: how long a wait may take before the test fails (hang detection, not a timing check)


@dataclass
class RosEnv:
    domain_id: int
    env: dict[str, str]
    log_dir: Path

    def node(self, name: str, ros_args: list[str], extra_args: tuple[str, ...] = ()) -> ManagedProcess:
        """An inverse_dynamics_node process (not started) whose output goes to <log_dir>/<name>.log."""
        return node_process(ros_args, self.env, self.log_dir / f"{name}.log", extra_args=extra_args)


@pytest.fixture(scope="session")
def ros_env(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RosEnv]:
    """A leased domain and the environment for it, also applied to this process (for its own rclpy context)."""
    log_dir = tmp_path_factory.mktemp("ros_log")
    with DomainLease() as lease:
        assert lease.domain_id is not None
        env = ros_environment(lease.domain_id, log_dir, fast_discovery=True)  # new nodes found in 0.2 s, not 3
        saved = {k: os.environ.get(k) for k in ENVIRONMENT_KEYS}
        os.environ.update({k: env[k] for k in ENVIRONMENT_KEYS if k in env})
        try:
            yield RosEnv(lease.domain_id, env, log_dir)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v


@pytest.fixture(scope="session")
def ros_context(ros_env: RosEnv) -> Iterator[Any]:
    """An rclpy context of its own (not the global one), initialised in the leased domain."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_env.domain_id, signal_handler_options=SignalHandlerOptions.NO)
    yield context
    rclpy.try_shutdown(context=context)


class Probe:
    """The test's side of the wire: publishers, collecting subscriptions, parameter calls, waits."""

    def __init__(self, context: Any, name: str = "probe") -> None:
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.node = Node(name, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.received: dict[str, list[Any]] = {}
        self._clients: dict[str, Any] = {}

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()

    # -------------------------------------------------------------- wires
    def publisher(self, msg_type: Any, topic: str, qos: Any = 10) -> Any:
        return self.node.create_publisher(msg_type, topic, qos)

    def collect(self, msg_type: Any, topic: str, qos: Any = 10) -> list[Any]:
        """Subscribe and append every message to self.received[topic] (also returned)."""
        box = self.received.setdefault(topic, [])
        self.node.create_subscription(msg_type, topic, box.append, qos)
        return box

    def spin_until(
        self,
        done: Callable[[], bool],
        timeout: float = DEADLINE,
        what: str = "condition",
        process: ManagedProcess | None = None,
    ) -> None:
        """Spin until done(); on a timeout, fail with `what` (and the node's output, when given its process)."""
        end = time.monotonic() + timeout
        while not done():
            if time.monotonic() > end:
                log = f"\nnode output:\n{process.output()[-3000:]}" if process is not None else ""
                raise AssertionError(f"timed out after {timeout:g} s waiting for {what}{log}")
            self.executor.spin_once(timeout_sec=0.02)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)

    def wait_for_match(self, publisher: Any, subscribers: int = 1, process: ManagedProcess | None = None) -> None:
        def matched() -> bool:
            if process is not None and not process.running():
                raise AssertionError(f"the node exited early:\n{process.output()}")
            return publisher.get_subscription_count() >= subscribers

        self.spin_until(matched, what=f"{subscribers} subscriber(s) on {publisher.topic_name}", process=process)

    def wait_for_publishers(self, topic: str, count: int = 1, process: ManagedProcess | None = None) -> None:
        def matched() -> bool:
            if process is not None and not process.running():
                raise AssertionError(f"the node exited early:\n{process.output()}")
            return self.node.count_publishers(topic) >= count

        self.spin_until(matched, what=f"a publisher on {topic}", process=process)

    # -------------------------------------------------------------- parameters
    def _parameter_client(self, node_name: str) -> Any:
        from rclpy.parameter_client import AsyncParameterClient

        client = self._clients.get(node_name)
        if client is None:
            client = self._clients[node_name] = AsyncParameterClient(self.node, node_name)
        self.spin_until(client.services_are_ready, what=f"{node_name}'s parameter services")
        return client

    def set_parameters(self, node_name: str, values: dict[str, Any]) -> list[Any]:
        """Set parameters on a remote node (one request, each parameter on its own); the SetParametersResult list."""
        from rclpy.parameter import Parameter

        future = self._parameter_client(node_name).set_parameters([Parameter(k, value=v) for k, v in values.items()])
        self.spin_until(future.done, what="set_parameters")
        return list(future.result().results)

    def get_parameters(self, node_name: str, names: list[str]) -> dict[str, Any]:
        from rclpy.parameter import parameter_value_to_python

        future = self._parameter_client(node_name).get_parameters(names)
        self.spin_until(future.done, what="get_parameters")
        return {n: parameter_value_to_python(v) for n, v in zip(names, future.result().values)}


@pytest.fixture
def probe(ros_context: Any) -> Iterator[Probe]:
    p = Probe(ros_context, name=f"probe_{os.getpid()}_{time.monotonic_ns() % 10**6}")
    yield p
    p.close()


@pytest.fixture(scope="module", name="probe")
def module_probe(request: pytest.FixtureRequest, ros_context: Any) -> Iterator[Probe]:
    """`probe`, one for the whole test module (import `module_probe` instead of `probe`), named after the module."""
    p = Probe(ros_context, name=f"{request.module.__name__.rpartition('.')[2]}_probe")
    yield p
    p.close()
