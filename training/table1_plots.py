"""table1.png (the rows' accuracies with their 95% intervals) and reliability.png (each network's
reliability diagram before and after its temperature, training/calibration.py)."""

from pathlib import Path

import numpy as np

from drake_grasp import storage
from training.table1_markdown import split_description


def plot(result: dict, path: Path) -> None:
    # matplotlib, and its Agg backend for the whole process, only when a plot is drawn.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result["rows"] + result.get("reference_rows", [])
    fig, ax = plt.subplots(figsize=(9, 4))
    accuracy = np.array([100 * r["accuracy"] for r in rows])
    intervals = np.array([[100 * v for v in r["interval_95"]] for r in rows])
    ax.bar(range(len(rows)), accuracy, yerr=[accuracy - intervals[:, 0], intervals[:, 1] - accuracy], capsize=4,
           color=["0.6" if r.get("reference") else "tab:blue" for r in rows])
    ax.set_xticks(range(len(rows)), [r["method"] for r in rows], rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("test accuracy (%)")
    ax.set_ylim(0, 100)
    ax.set_title(f"Table 1 ({split_description(result)}; 95% intervals over objects)", fontsize=9)
    fig.tight_layout()
    with storage.replacing(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)


def reliability_plot(result: dict, path: Path) -> None:
    """One panel per network row: success rate against mean predicted probability per bin of its
    pooled test predictions, before and after the temperature, the diagonal a calibrated model's;
    each point's area grows with its bin's share of the trials. Nothing is drawn without network rows."""
    rows = [row for row in result["rows"] if "calibration" in row]
    if not rows:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = min(4, len(rows))
    lines = -(-len(rows) // columns)
    fig, axes = plt.subplots(lines, columns, figsize=(3.0 * columns, 3.0 * lines), squeeze=False)
    for ax, row in zip(axes.flat, rows):
        c = row["calibration"]
        ax.plot([0, 1], [0, 1], color="0.6", lw=0.8)
        for name, colour, label in (("before", "tab:red", "sigmoid"), ("after", "tab:blue", "sigmoid(z/T)")):
            bins = c[f"reliability_{name}"]
            kept = [k for k, n in enumerate(bins["counts"]) if n]
            total = sum(bins["counts"])
            ax.scatter([bins["mean_probability"][k] for k in kept], [bins["success_rate"][k] for k in kept],
                       s=[10 + 300 * bins["counts"][k] / total for k in kept], color=colour, alpha=0.6,
                       label=f"{label}: ECE {100 * c[f'ece_{name}']:.1f}%")
        ax.axvline(c["confident_after"]["threshold"], color="0.8", ls="--", lw=0.8)
        ax.set_xlim(0, 1)
        ax.set_ylim(-0.02, 1.02)
        ax.set_title(row["method"], fontsize=9)
        ax.set_xlabel("predicted p (bin mean)", fontsize=8)
        ax.set_ylabel("success rate", fontsize=8)
        for handle in ax.legend(fontsize=6, loc="upper left").legend_handles:
            handle.set_sizes([20])  # the legend's markers at one size, not the first bin's
    for ax in list(axes.flat)[len(rows):]:
        ax.axis("off")
    fig.suptitle(f"Reliability on the test objects ({len(result['splits'])} splits pooled, "
                 f"{rows[0]['calibration']['bins']} bins)", fontsize=10)
    fig.tight_layout()
    with storage.replacing(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
