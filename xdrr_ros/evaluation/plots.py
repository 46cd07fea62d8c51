# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Figures of the experiments' JSON documents (matplotlib, Agg backend)."""
from __future__ import annotations

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_table(doc, path):
    """PNG of the table: rms_mm per level x metric, one block per condition (+ mean row)."""
    plt = _pyplot()
    metrics, levels = doc["metrics"], doc["levels"]
    fig, axes = plt.subplots(2, 1, figsize=(1.6 + 1.3 * len(metrics), 1.2 + 0.75 * (len(levels) + 2)))
    for ax, cond in zip(axes, ("superimposed", "isolated")):
        cells = []
        for lv in levels + ["mean"]:
            line = []
            for m in metrics:
                if lv == "mean":
                    line.append(f"{doc['mean_rms_mm'][cond][m]:.2f}")
                else:
                    r = next(r for r in doc["rows"] if r["condition"] == cond and r["metric"] == m
                             and r["level"] == lv)
                    line.append(f"{r['rms_mm']:.2f} ({100 * r['success_rate']:.0f}%)")
            cells.append(line)
        ax.axis("off")
        ax.set_title(f"{'All objects superimposed' if cond == 'superimposed' else 'Isolated vertebra'}: "
                     f"landmark RMS mm (share < {doc['success_threshold_mm']:g} mm)", fontsize=8)
        tab = ax.table(cellText=cells, rowLabels=levels + ["mean"], colLabels=[m.replace("_", " ") for m in metrics],
                       loc="center", cellLoc="center")
        tab.auto_set_font_size(False)
        tab.set_fontsize(8)
        tab.scale(1.0, 1.3)
    fig.suptitle(f"Table II, {doc['trials']} trials/cell, {doc['patch_size']} px, seed {doc['seed']}",
                 fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_convergence(examples, path):
    """PNG of convergence curves (best -cost per CMA-ES iteration, as paper Fig. 9)."""
    plt = _pyplot()
    metrics = list(dict.fromkeys(ex["metric"] for ex in examples))
    fig, axes = plt.subplots(1, max(1, len(metrics)), figsize=(4.2 * max(1, len(metrics)), 3.4), squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        for ex in (e for e in examples if e["metric"] == metric):
            ax.plot(np.arange(1, len(ex["history"]) + 1), ex["history"],
                    label=f"{ex['level']} {ex['condition']} (RMS {ex['rms_mm']:.2f} mm)")
        ax.set_title(f"{metric}: best -cost per iteration (Eq. 4, Fig. 9)", fontsize=8)
        ax.set_xlabel("CMA-ES iteration (population 10)", fontsize=8)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_pose_errors(variants, levels, path):
    """PNG of paper Fig. 13: box plots per level of the final translation errors (mm, top row: x, y, z of
    the true vertebra frame) and rotation errors (deg, bottom row: rx, ry, rz)."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(min(16.0, 4.0 + 0.25 * len(levels) * 3), 6.0), sharex=True)
    for row, (key, unit) in enumerate((("final_translation_error_mm", "mm"), ("final_rotation_error_deg", "deg"))):
        for axis in range(3):
            data = [[r[key][axis] for v in variants for r in v["rows"] if r["level"] == lv] for lv in levels]
            ax = axes[row, axis]
            ax.boxplot(data)
            ax.set_xticks(range(1, len(levels) + 1), levels)
            ax.axhline(0.0, color="0.6", lw=0.6)
            ax.set_title(f"{'t' if row == 0 else 'r'}{'xyz'[axis]} error ({unit})", fontsize=8)
            ax.tick_params(labelsize=6)
    fig.suptitle(f"Pose errors per level after the pipeline ({len(variants)} variants)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
