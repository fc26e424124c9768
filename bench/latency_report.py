"""What bench/node_latency.py prints: one run's result and row, and the summary of the alternating runs against
the targets (the orchestrator that makes the runs is node_latency.py)."""

from __future__ import annotations

import statistics
from dataclasses import dataclass


@dataclass
class RunResult:
    kind: str  # node | relay
    index: int
    sent: int  # measured inputs
    received: int  # measured inputs with an output
    lost: int
    unmatched: int  # outputs that match no input (should be 0)
    p50_ms: float
    p99_ms: float
    max_ms: float
    first_output_s: float  # from the process's start to the first output of any input
    ready_s: float  # from the process's start to the node's "ready" log line (subscribed, about to spin); relay: nan
    publish_rate_hz: float
    stop_s: float  # SIGINT to exit
    others_cpu: float  # CPUs' worth of time that processes outside this run used meanwhile (the machine is shared)
    cpu_us_per_input: float  # CPU time of the node (or relay) process, all its threads, per measured input
    term_messages_per_input: float  # messages the listener took on the term topics, per input (node: 7; relay: 0)
    exit_code: int | None


COLUMNS = (
    f"{'run':<8} {'p50 ms':>8} {'p99 ms':>8} {'max ms':>8} {'lost':>6} {'unmatched':>9} {'ready s':>7} "
    f"{'first out s':>11} "
    f"{'pub Hz':>7} {'stop s':>6} {'exit':>4} {'others CPU':>10} {'CPU µs/input':>12} {'terms/input':>11}"
)


def row(r: RunResult) -> str:
    return (
        f"{r.kind + str(r.index):<8} {r.p50_ms:8.3f} {r.p99_ms:8.3f} {r.max_ms:8.2f} {r.lost:6d} {r.unmatched:9d} "
        f"{r.ready_s:7.2f} {r.first_output_s:11.2f} {r.publish_rate_hz:7.0f} {r.stop_s:6.2f} "
        f"{r.exit_code!s:>4} {r.others_cpu:10.2f} "
        f"{r.cpu_us_per_input:12.0f} {r.term_messages_per_input:11.2f}"
    )


def summary(results: list[RunResult], reliability: str) -> dict[str, bool]:
    """The medians of the alternating runs' ratios, the losses, the starts, and the targets met; printed."""
    node = [r for r in results if r.kind == "node"]
    relay = [r for r in results if r.kind == "relay"]
    p50_ratios = [n.p50_ms / r.p50_ms for n, r in zip(node, relay)]
    p99_ratios = [n.p99_ms / r.p99_ms for n, r in zip(node, relay)]
    med = statistics.median
    print(
        f"median node/relay ratio (pairs of alternating runs): p50 {med(p50_ratios):.2f}  p99 {med(p99_ratios):.2f}"
        f"   [per pair p50 {', '.join(f'{x:.2f}' for x in p50_ratios)}; "
        f"p99 {', '.join(f'{x:.2f}' for x in p99_ratios)}]"
    )
    print(
        f"medians: node p50 {med(r.p50_ms for r in node):.3f} ms, p99 {med(r.p99_ms for r in node):.3f} ms; "
        f"relay p50 {med(r.p50_ms for r in relay):.3f} ms, p99 {med(r.p99_ms for r in relay):.3f} ms"
    )
    print(
        f"lost: node {sum(r.lost for r in node)} of {sum(r.sent for r in node)}, relay {sum(r.lost for r in relay)} of "
        f"{sum(r.sent for r in relay)}; CPU per input: node {med(r.cpu_us_per_input for r in node):.0f} µs, relay "
        f"{med(r.cpu_us_per_input for r in relay):.0f} µs (medians)"
    )
    print(
        f"start: node to ready (its own start-up) {', '.join(f'{r.ready_s:.2f}' for r in node)} s; to first output "
        f"{', '.join(f'{r.first_output_s:.2f}' for r in node)} s; relay to first output "
        f"{', '.join(f'{r.first_output_s:.2f}' for r in relay)} s (beyond start-up: DDS discovery, the same for both)"
    )
    verdict = {
        "p50 ratio <= 1.2": med(p50_ratios) <= 1.2,
        "p99 ratio <= 1.2": med(p99_ratios) <= 1.2,
        "node lost <= relay lost": sum(r.lost for r in node) <= sum(r.lost for r in relay),
        "0 lost (reliable)": reliability != "reliable" or sum(r.lost for r in node) == 0,
        "start to first output <= 2 s": all(r.first_output_s <= 2.0 for r in node),
        "SIGINT stop, exit 0": all(r.exit_code == 0 and r.stop_s <= 2.0 for r in node),
    }
    print("targets: " + "; ".join(f"{k}: {'yes' if v else 'NO'}" for k, v in verdict.items()))
    return verdict
