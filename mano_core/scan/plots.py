"""The seed's generalization plots (Fig. 2 and Fig. 3) from ``results.json`` (matplotlib)."""

from __future__ import annotations

import io
import os

from ..fileio import atomic_write

STYLE = {"initial": ("tab:gray", "initial model (before training)"),
         "right_only": ("tab:red", "right hands only (no mirroring)"),
         "augmented": ("tab:blue", "right + mirrored left hands")}


def _plot(results: dict, names, title: str, note: str, path: str | os.PathLike) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=100)
    for name, label in names:
        r = results["models"][name]
        colour = STYLE[name][0]
        ax.plot(r["k"], r["s2m_mm"], "o-", color=colour, label=label, ms=4)
    ax.set_xlabel("number of pose-space components (0 = full space)")
    ax.set_ylabel("mean scan-to-mesh error (mm)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.text(0.01, 0.01, note, fontsize=7, color="0.3")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    atomic_write(path, buf.getvalue())


def write_plots(results: dict, out_dir: str | os.PathLike) -> list[str]:
    """Write ``fig2_mirroring.png`` and ``fig3_training.png`` into ``out_dir``."""
    d = os.fspath(out_dir)
    seed = results["seed_figures_mm"]
    n = results["dataset"]["test_scans"]
    fig2 = os.path.join(d, "fig2_mirroring.png")
    _plot(results, [("right_only", STYLE["right_only"][1]), ("augmented", STYLE["augmented"][1])],
          f"Mirroring augmentation (synthetic scans, {n} test scans, both hands)",
          f"Synthetic data. Seed (MANO scans), full space: right only "
          f"{seed['fig2']['right_only']} mm, augmented {seed['fig2']['augmented']} mm.", fig2)
    fig3 = os.path.join(d, "fig3_training.png")
    _plot(results, [("initial", STYLE["initial"][1]), ("augmented", "trained (augmented)")],
          f"Before and after training (synthetic scans, {n} test scans)",
          f"Synthetic data. Seed (MANO scans), full space: initial {seed['fig3']['initial']} "
          f"mm, trained {seed['fig3']['trained']} mm.", fig3)
    return [fig2, fig3]
