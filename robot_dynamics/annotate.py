"""`robot-dynamics annotate`: a trajectory in a YAML or CSV file, written again with every point's effort filled in
— what the node does to a `joint_trajectory` message (robot_dynamics.feedforward.trajectory), for files.

    robot-dynamics annotate plan.yaml --params config/panda_node.yaml -o plan_with_effort.yaml
    ros2 topic echo --once /planned_trajectory > plan.yaml && robot-dynamics annotate plan.yaml --model robot.urdf

YAML: a trajectory_msgs/JointTrajectory as `ros2 topic echo` prints it (`joint_names`, `points` with
`positions`, `velocities`, `accelerations`; a header and `time_from_start` are kept), one document or several
separated by `---`. Every point gets `effort`. CSV: one row per point with columns `position.<joint>`,
`velocity.<joint>`, `acceleration.<joint>` (the names `process --csv` writes), any others kept as they are;
`effort.<joint>` columns are added (or replaced). The output has the input's format.
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
from pathlib import Path
from typing import Any

from robot_dynamics.errors import ModelError

FIELDS = (("positions", "position"), ("velocities", "velocity"), ("accelerations", "acceleration"))


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `annotate` subcommand."""
    from robot_dynamics.bags.commands import add_node_arguments

    p = subparsers.add_parser(
        "annotate",
        help="fill a trajectory file's efforts by inverse dynamics (YAML JointTrajectory or CSV)",
        description="Read a trajectory (YAML as `ros2 topic echo` prints a trajectory_msgs/JointTrajectory, or CSV "
        "with position.<joint>, velocity.<joint>, acceleration.<joint> columns), compute every point's effort as the "
        "node's command (its command_terms, clamped), and write it with the efforts filled in.",
    )
    p.add_argument("trajectory", metavar="FILE", help="a .yaml/.yml or .csv trajectory")
    add_node_arguments(p, trajectories=True)
    p.add_argument("-o", "--output", metavar="FILE", help="where to write (default: standard output)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from robot_dynamics.bags.node_setup import NodeOptions, node_pipeline
    from robot_dynamics.files import writable_path

    path = Path(args.trajectory)
    kind = path.suffix.lower()
    if kind not in (".yaml", ".yml", ".csv"):
        raise ModelError(f"{path}: a trajectory file is .yaml, .yml or .csv")
    if args.output is not None:
        writable_path(args.output, "output")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"cannot read {path}: {getattr(exc, 'strerror', None) or exc}") from None
    options = NodeOptions.of(args)
    _, pipeline, _, notes = node_pipeline(options)
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    out, count = (annotate_csv if kind == ".csv" else annotate_yaml)(text, pipeline, str(path))
    if args.output is None:
        sys.stdout.write(out)
    else:
        try:
            Path(args.output).write_text(out, encoding="utf-8")
        except OSError as exc:
            raise ModelError(f"cannot write {args.output}: {exc.strerror or exc}") from None
        print(f"wrote {args.output} ({count} points)", file=sys.stderr)
    return 0


def _annotated(pipeline: Any, names: list[str], rows: list[tuple[Any, ...]], where: str) -> Any:
    from robot_dynamics.feedforward.checks import Rejection
    from robot_dynamics.feedforward.trajectory import annotate, points

    result = annotate(pipeline, points(names, rows))
    if isinstance(result, Rejection):
        raise ModelError(f"{where}: {result.detail}")
    return result.effort


# ---------------------------------------------------------------------------------------------- YAML
def annotate_yaml(text: str, pipeline: Any, where: str) -> tuple[str, int]:
    import yaml

    try:
        documents = [d for d in yaml.safe_load_all(text) if d is not None]
    except yaml.YAMLError as exc:
        raise ModelError(f"{where}: not YAML: {' '.join(str(exc).split())[:200]}") from None
    if not documents:
        raise ModelError(f"{where}: no trajectory in the file")
    out, count = [], 0
    for number, doc in enumerate(documents):
        place = where if len(documents) == 1 else f"{where}, trajectory {number + 1}"
        if (
            not isinstance(doc, dict)
            or not isinstance(doc.get("joint_names"), list)
            or not isinstance(doc.get("points"), list)
        ):
            raise ModelError(f"{place}: expected a JointTrajectory with joint_names and points")
        rows = []
        for k, point in enumerate(doc["points"]):
            if not isinstance(point, dict):
                raise ModelError(f"{place}: point {k} is not a mapping")
            rows.append(tuple(_numbers(point.get(key, []), f"{place}: point {k} {key}") for key, _ in FIELDS))
        effort = _annotated(pipeline, [str(n) for n in doc["joint_names"]], rows, place)
        points = [{**point, "effort": [float(x) for x in e]} for point, e in zip(doc["points"], effort)]
        out.append(yaml.safe_dump({**doc, "points": points}, sort_keys=False, default_flow_style=None))
        count += len(points)
    return "---\n".join(out), count


def _numbers(values: Any, where: str) -> list[float]:
    if not isinstance(values, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        raise ModelError(f"{where} must be a list of numbers, got {values!r:.80}")
    return [float(v) for v in values]


# ---------------------------------------------------------------------------------------------- CSV
def annotate_csv(text: str, pipeline: Any, where: str) -> tuple[str, int]:
    table = list(csv.reader(io.StringIO(text)))
    if not table or not table[0]:
        raise ModelError(f"{where}: empty CSV")
    header, body = table[0], [row for row in table[1:] if row]
    names = [h.split(".", 1)[1] for h in header if h.startswith("position.")]
    if not names:
        raise ModelError(f"{where}: no position.<joint> columns (the header is {', '.join(header)[:200]})")
    column = {h: k for k, h in enumerate(header)}
    rows = []
    for line, row in enumerate(body, start=2):
        if len(row) != len(header):
            raise ModelError(f"{where}, line {line}: {len(row)} values for {len(header)} columns")
        fields = []
        for _, prefix in FIELDS:
            values = []
            for name in names:
                key = f"{prefix}.{name}"
                if key not in column:
                    raise ModelError(f"{where}: no {key} column (a trajectory's {prefix} is required, never 0)")
                values.append(_number(row[column[key]], f"{where}, line {line}, {key}"))
            fields.append(values)
        rows.append(tuple(fields))
    effort = _annotated(pipeline, names, rows, where)
    kept = [k for k, h in enumerate(header) if not h.startswith("effort.")]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow([header[k] for k in kept] + [f"effort.{n}" for n in names])
    for row, e in zip(body, effort):
        writer.writerow([row[k] for k in kept] + [repr(float(x)) for x in e])
    return out.getvalue(), len(body)


def _number(text: str, where: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ModelError(f"{where}: not a number: {text!r:.40}") from None
