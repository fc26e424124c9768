"""PNG plots of the model's terms over time (matplotlib, headless)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from robot_dynamics.errors import ModelError
from robot_dynamics.terms import Terms

FIGURE_DPI = 100
PANEL_SIZE = (8.0, 2.6)  # inches per joint panel


def plot_terms(
    path: str | Path,
    t: np.ndarray,
    terms: Terms,
    joint_names: Sequence[str],
    q: np.ndarray | None = None,
    title: str = "",
    measured: np.ndarray | None = None,
) -> Path:
    """One panel per joint: τ and its inertia, Coriolis/centrifugal and gravity terms over t (and q on a twin axis);
    `measured` (N, n), NaN where there is none: the measured torque beside the model's τ, with the residual's RMS."""
    import matplotlib

    matplotlib.use("Agg")  # no display: always write the file
    import matplotlib.pyplot as plt

    n = len(joint_names)
    fig, axes = plt.subplots(n, 1, figsize=(PANEL_SIZE[0], PANEL_SIZE[1] * n), sharex=True, squeeze=False)
    for k, ax in enumerate(axes[:, 0]):
        ax.plot(t, terms.total[:, k], color="black", lw=1.8, label="τ (total)")
        if measured is not None and np.isfinite(measured[:, k]).any():
            error = measured[:, k] - terms.total[:, k]
            rms = float(np.sqrt(np.nanmean(error**2)))
            ax.plot(t, measured[:, k], color="tab:red", lw=0.9, alpha=0.8, label=f"τ measured (residual RMS {rms:.3g})")
        ax.plot(t, terms.inertia[:, k], lw=1.2, label=r"inertia $D(q)\ddot{q}$")
        ax.plot(t, terms.coriolis[:, k], lw=1.2, label=r"Coriolis/centrifugal $h(q,\dot{q})$")
        ax.plot(t, terms.gravity[:, k], lw=1.2, label=r"gravity $C(q)$")
        for name, values in (("friction", terms.friction), ("external Jᵀw", terms.external), ("drive", terms.drive)):
            if np.any(values[:, k]):
                ax.plot(t, values[:, k], lw=1.0, ls="--", label=name)
        ax.set_ylabel(f"{joint_names[k]}\nN·m / N")
        ax.grid(True, alpha=0.3)
        if q is not None:
            twin = ax.twinx()
            twin.plot(t, q[:, k], color="gray", lw=0.8, ls=":", label="q")
            twin.set_ylabel("q (rad / m)", color="gray")
        if k == 0 or measured is not None:  # each panel has its own residual
            ax.legend(loc="upper right", fontsize=7, ncol=2)
    axes[-1, 0].set_xlabel("t (s)")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out = Path(path)
    try:
        fig.savefig(out, dpi=FIGURE_DPI)
    except OSError as exc:
        raise ModelError(f"cannot write the plot {out}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    return out
