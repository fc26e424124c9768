"""robot_dynamics.ros.diagnostics without a node: throttled warnings, timing windows, the status and its counters.
(test_ros_node.py reads the same status from a running node's /diagnostics.)"""

from __future__ import annotations

import numpy as np
import pytest

from robot_dynamics.feedforward.checks import Reason, Rejection
from robot_dynamics.ros.diagnostics import (
    NodeStatistics,
    Throttle,
    TimingWindow,
    diagnostic_array,
    percentiles_us,
    values_of,
)

NS = 1_000_000_000


def test_throttle_allows_one_warning_per_key_and_period_and_counts_the_rest():
    t = Throttle(period_ns=NS)
    assert t.allow("a", 0) == 0
    assert t.allow("a", NS // 2) is None
    assert t.allow("b", NS // 2) == 0
    assert t.allow("a", NS // 2 + 1) is None
    assert t.allow("a", NS + 1) == 2


def test_timing_window_and_percentiles():
    w = TimingWindow(capacity=4)
    assert percentiles_us(w.take()) is None
    for v in (1000, 2000, 3000, 4000, 5000):
        w.add(v)
    values = w.take()
    assert len(values) == 4  # the ring keeps the newest `capacity`
    p50, p99 = percentiles_us(values)
    assert 2.0 <= p50 <= 5.0 and p99 <= 5.0
    assert len(w.take()) == 0


def test_statistics_status_counts_by_reason_and_clamps():
    s = NodeStatistics(["a", "b"])
    s.status(0, model_line="m", settings_line="s")
    for _ in range(3):
        s.received()
    s.rejected(Rejection(Reason.NON_FINITE, "x"))
    s.processed(np.array([True, False]), 1000, 2000)
    s.processed(np.array([False, False]), 3000, 4000)
    level, message, pairs = s.status(2 * NS, model_line="the model", settings_line="s")
    d = dict(pairs)
    assert level == 1 and "1 input(s) rejected" in message and "1 command(s) clamped" in message
    assert d["model"] == "the model" and d["input rate (Hz)"] == "1.5"
    assert d["rejected: non_finite"] == "1" and d["rejected: empty"] == "0" and d["rejected"] == "1"
    assert d["effort-limit clamps"] == "1" and d["clamped: a"] == "1" and d["clamped: b"] == "0"
    assert d["last rejection"] == "non_finite: x"
    assert float(d["compute time p50 (us)"]) == pytest.approx(2.0)
    assert {f"rejected: {r.value}" for r in Reason} <= set(d)
    level, message, _ = s.status(3 * NS, model_line="m", settings_line="s")
    assert level == 1 and message == "no joint_states in the last period"


def test_the_status_before_any_input_and_while_waiting_for_a_model():
    s = NodeStatistics()
    s.status(0, model_line="", settings_line="")
    assert s.status(NS, model_line="m", settings_line="s")[:2] == (0, "waiting for joint_states")
    level, message, _ = s.status(2 * NS, model_line="", settings_line="", waiting_for="the model on /robot_description")
    assert (level, message) == (1, "waiting for the model on /robot_description")


def test_the_diagnostic_array_carries_the_status():
    from builtin_interfaces.msg import Time

    msg = diagnostic_array(Time(sec=3, nanosec=4), "/n: inverse dynamics", "model.urdf", 1, "hello", [("k", "v")])
    status = msg.status[0]
    assert msg.header.stamp == Time(sec=3, nanosec=4) and status.level == b"\x01" and status.message == "hello"
    assert status.name == "/n: inverse dynamics" and status.hardware_id == "model.urdf"
    assert values_of(msg) == {"k": "v"}
