"""The figures of bench/robustness.py: which command answers which input, ages, losses, RSS, and the targets.

Each `*_figures(run, ...)` takes what `robustness.run_part` collected for one part (the publisher's stamps and
schedule, the receiver's commands and last /diagnostics, the node's RSS samples, log and exit) and returns the
lines to print and {target: met}.
"""

from __future__ import annotations

import argparse
import re
from typing import Any

import numpy as np

NS = 1_000_000_000
PERIOD = 60_000  # distinct inputs; input k repeats input k - PERIOD
FLOOD_TARGET_MS = 10.0
RSS_TARGET_MB = 5.0
LONGEST_LINE = 500  # characters of one log line
SATURATED = 0.9  # of the machine's CPUs busy: the harness may be the limit
LOG_LINE = re.compile(r"^\[(DEBUG|INFO|WARN|ERROR|FATAL)\] \[[\d.]+\] \[([^\]]*)\]: ")


def input_indexes(residue: np.ndarray, period: int) -> np.ndarray:
    """The input each command answers, in arrival order: the first k after the previous one with k ≡ residue (mod
    period); -1 for a command that matches no input."""
    out = np.full(len(residue), -1, dtype=np.int64)
    last = -1
    for i, r in enumerate(residue.tolist()):
        if r >= 0:
            last = last + 1 + (r - last - 1) % period
            out[i] = last
    return out


def phase(run: dict[str, Any], name: str) -> dict[str, Any]:
    return next(p for p in run["plan"] if p["name"] == name)


def reached(p: dict[str, Any]) -> float:
    """The rate the publisher reached in a phase, Hz."""
    return (p["count"] - 1) / max((p["end_ns"] - p["start_ns"]) / NS, 1e-9)


def harness_line(run: dict[str, Any], p: dict[str, Any], cpus: int) -> str:
    """What the harness did in a phase; it says when it may have limited the figure (a slow publisher, busy CPUs)."""
    limits = []
    if reached(p) < 0.95 * p["rate"]:
        limits.append(f"the publisher reached only {reached(p):.0f} Hz of {p['rate']:.0f}")
    if run["busy"] >= SATURATED * cpus:
        limits.append(f"the {cpus} CPUs were saturated")
    verdict = f"LIMITED BY THE HARNESS: {'; '.join(limits)}" if limits else "not limited by the harness"
    return (
        f"  harness: {run['busy']:.2f} of {cpus} CPUs busy ({run['ours']:.2f} of them this run's three processes); "
        f"{verdict}"
    )


def log_lines(log: str) -> tuple[int, int, int, int]:
    """(lines, lines outside the node's own logging, longest warning or error, longest line) of the node's output.

    The warnings are what the inputs make the node say; the longest line is its start-up line (the model's file
    path and description), which no input changes."""
    lines = log.splitlines()
    outside = longest_warning = 0
    for line in lines:
        found = LOG_LINE.match(line)
        if found is None or not found.group(2).endswith("inverse_dynamics"):
            outside += 1
        elif found.group(1) in ("WARN", "ERROR", "FATAL"):
            longest_warning = max(longest_warning, len(line))
    return len(lines), outside, longest_warning, max((len(line) for line in lines), default=0)


def fuzz_figures(run: dict[str, Any], cpus: int) -> tuple[list[str], dict[str, bool]]:
    fuzz, valid = phase(run, "fuzz"), phase(run, "valid")
    sent = fuzz["count"] + valid["count"]
    d = run["receiver"]["diagnostics"]
    received, processed, rejected = (int(d.get(k, -1)) for k in ("messages received", "messages processed", "rejected"))
    answered = len(set(run["residue"][run["residue"] >= 0].tolist()))
    lines, outside, longest, longest_line = log_lines(run["log"])
    verdict = {
        "fuzz: nothing non-finite": run["receiver"]["non_finite"] == 0,
        "fuzz: every input counted": received == sent and processed + rejected == received,
        "fuzz: valid inputs answered": answered == valid["count"],
        "fuzz: node alive": run["alive"],
        "fuzz: no stderr outside the node's logging": outside == 0,
        f"fuzz: warning lines <= {LONGEST_LINE} characters": longest <= LONGEST_LINE,
    }
    out = [
        f"fuzz: {fuzz['count']} raw messages at {fuzz['rate']:.0f} Hz (reached {reached(fuzz):.0f} Hz), then "
        f"{valid['count']} valid at {valid['rate']:.0f} Hz",
        f"  non-finite numbers published: {run['receiver']['non_finite']} (target 0)",
        f"  node received {received} of {sent} sent; processed {processed} + rejected {rejected} = "
        f"{processed + rejected} (target: all received, all counted)",
        f"  valid inputs answered: {answered} of {valid['count']}; node alive: {'yes' if run['alive'] else 'NO'}",
        f"  node output: {lines} lines, {outside} outside its own logging (target 0); longest warning {longest} "
        f"characters (target <= {LONGEST_LINE}), longest line {longest_line} (the start-up line)",
    ]
    out.append(harness_line(run, fuzz, cpus))
    return out, verdict


def depth_words(depth: int) -> str:
    return f"input and output depth {depth}" if depth else "default settings (reliable, keep-last 10)"


def flood_figures(run: dict[str, Any], args: argparse.Namespace, cpus: int) -> tuple[list[str], dict[str, bool]]:
    flood = phase(run, "flood")
    index = input_indexes(run["residue"], PERIOD)
    ok = index >= 0
    arrival, index = run["arrival"][ok], index[ok]
    age_ms = (arrival - run["stamps"][index]) / 1e6
    after = arrival > flood["end_ns"]
    during = (arrival >= flood["start_ns"]) & ~after
    late = after & (age_ms >= FLOOD_TARGET_MS)
    worst = float(age_ms[after].max()) if after.any() else float("nan")
    settle = (arrival[late].max() - flood["end_ns"]) / 1e9 if late.any() else 0.0
    seconds = (flood["end_ns"] - flood["start_ns"]) / NS
    d = run["receiver"]["diagnostics"]
    which = f"depth {args.flood_depth}" if args.flood_depth else "default settings"
    # The target is for the default settings; deep queues are shown for the record (`max_input_delay` is their remedy).
    target = (
        f"target < {FLOOD_TARGET_MS:g} ms" if not args.flood_depth else "for the record: the target is for the defaults"
    )
    verdict = (
        {}
        if args.flood_depth
        else {
            f"flood ({which}): oldest input behind a command after it < {FLOOD_TARGET_MS:g} ms": worst < FLOOD_TARGET_MS
        }
    )
    out = [
        f"flood: {flood['count']} inputs at {flood['rate']:.0f} Hz (reached {reached(flood):.0f} Hz), 1 kHz before "
        f"and after; the node's {depth_words(args.flood_depth)}, the publisher's and receiver's depth {args.depth}",
        f"  after the flood: {int(after.sum())} commands; the oldest input behind one was {worst:.1f} ms old "
        f"({target}); {int(late.sum())} commands for inputs >= {FLOOD_TARGET_MS:g} ms old, "
        f"the last {settle:.2f} s after the flood ended",
        f"  during the flood: {int(during.sum()) / max(seconds, 1e-9):.0f} commands/s, input age p50 "
        f"{np.median(age_ms[during]) if during.any() else float('nan'):.1f} ms, max "
        f"{age_ms[during].max() if during.any() else float('nan'):.1f} ms; node counts: received "
        f"{d.get('messages received', '?')}, processed {d.get('messages processed', '?')}, rejected "
        f"{d.get('rejected', '?')} of {len(run['stamps'])} sent",
    ]
    out.append(harness_line(run, flood, cpus))
    return out, verdict


def soak_figures(run: dict[str, Any], args: argparse.Namespace, cpus: int) -> tuple[list[str], dict[str, bool]]:
    soak = phase(run, "soak")
    index = input_indexes(run["residue"], PERIOD)
    window = slice(soak["first"], soak["first"] + soak["count"])
    answered = np.zeros(len(run["stamps"]), dtype=bool)
    answered[index[index >= 0]] = True
    lost = int(soak["count"] - answered[window].sum())
    d = run["receiver"]["diagnostics"]
    received = int(d.get("messages received", -1))
    rss = [(t, mb) for t, mb in run["rss"] if t >= soak["start_ns"]]
    minute = [mb for t, mb in rss if t >= soak["start_ns"] + 60 * NS]
    growth = minute[-1] - minute[0] if len(minute) >= 2 else float("nan")
    lag_ms = np.percentile(run["lag"][window], 99) / 1e6 if soak["count"] else float("nan")
    verdict = {
        f"soak: RSS growth after the first minute < {RSS_TARGET_MB:g} MB": growth < RSS_TARGET_MB,
        "soak: 0 lost": lost == 0,
        "soak: node alive": run["alive"] and run["exit"] == 0,
    }
    first = f"{minute[0]:.1f} MB at 1 min" if minute else "n/a (under a minute)"
    out = [
        f"soak: {soak['count'] / 60_000:.1f} min at {soak['rate']:.0f} Hz (reached {reached(soak):.1f} Hz; schedule "
        f"lag p99 {lag_ms:.2f} ms), reliable, depth {args.depth} on both sides",
        f"  node RSS {first} → {rss[-1][1] if rss else float('nan'):.1f} MB at the end: growth {growth:+.2f} MB "
        f"(target < {RSS_TARGET_MB:g} MB)",
        f"  lost: {lost} of {soak['count']} inputs without a command (target 0); the node received {received} of "
        f"{len(run['stamps'])} sent ({len(run['stamps']) - received} dropped by DDS before it), processed "
        f"{d.get('messages processed', '?')}; commands received {run['receiver']['received']}",
        f"  node alive at the end: {'yes' if run['alive'] else 'NO'}; SIGINT → exit {run['exit']} in "
        f"{run['stop_s']:.2f} s",
    ]
    out.append(harness_line(run, soak, cpus))
    return out, verdict
