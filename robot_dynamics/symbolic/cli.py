"""`robot-dynamics derive`: the lecture's closed-form torque equations of a model, as text, LaTeX, Python or C."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from robot_dynamics.errors import ModelError
from robot_dynamics.symbolic import FORMATS  # the package's __init__ imports no sympy: building the parser needs none


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `derive` subcommand."""
    p = subparsers.add_parser(
        "derive",
        help="derive the closed-form torque equations (inertia, Coriolis/centrifugal, gravity) with sympy",
        description=(
            "Derive τ_i = Σ_c D_ic q̈_c + Σ_cd h_icd q̇_c q̇_d + C_i in closed form, grouped as the lecture groups it: "
            "for each τ_i the coefficient of each q̈_c, of each q̇_c q̇_d product, and the gravity part."
        ),
    )
    p.add_argument("model", metavar="MODEL", help="DH (.yaml) or URDF file, or package://<pkg>/<path>")
    p.add_argument(
        "--symbolic", action="store_true", help="DH files: keep the file's parameters (m1, L1, r, g …) as symbols"
    )
    p.add_argument("--slender", action="store_true", help="DH files: drop the r² terms (cylinder radii → 0, L ≫ r)")
    p.add_argument("--format", choices=FORMATS, default="text", help="output: text (default), latex, python or c code")
    p.add_argument("--coefficients", action="store_true", help="text/latex: also list every D_ic, h_icd and C_i")
    p.add_argument("--base-link", help="URDF: the chain's first link (default: the root)")
    p.add_argument("--tip-link", help="URDF: the chain's last link (default: the single leaf)")
    p.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of standard output")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Derive, render and write; every problem is a ModelError (the cli prints it as one line, exit code 2)."""
    try:
        import sympy  # noqa: F401  (a tool dependency: say so plainly rather than with a traceback)
    except ModuleNotFoundError:
        raise ModelError("derive needs sympy: pip install sympy (or the package's [tools] extra)") from None
    from robot_dynamics.symbolic import derive, render

    model: object = args.model
    if args.model.startswith(("package://", "file://")):  # resolved as the node and the other tools resolve it
        from robot_dynamics.ros.model_file import resolve_model_file

        model = str(resolve_model_file(args.model))
    if args.base_link is not None or args.tip_link is not None:
        if args.symbolic or args.slender:
            raise ModelError("--base-link/--tip-link choose a URDF chain; --symbolic and --slender are for DH files")
        from robot_dynamics.sources import load_model

        model = load_model(str(model), base_link=args.base_link, tip_link=args.tip_link)
    form = derive(model, symbolic=args.symbolic, slender=args.slender)  # type: ignore[arg-type]
    text = render(form, args.format, coefficients=args.coefficients)
    if args.output is None:
        sys.stdout.write(text)
        return 0
    try:
        Path(args.output).write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ModelError(f"cannot write {args.output}: {exc.strerror or exc}") from None
    print(f"wrote {args.output}", file=sys.stderr)
    return 0
