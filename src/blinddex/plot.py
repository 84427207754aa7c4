"""Plot a run's learning curve from metrics.jsonl into <run>/learning_curve.png.

    python -m blinddex.plot runs/locomotion/imu_pe/seed0 [--out curve.png]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from blinddex.runs import read_metrics

PANELS = (
    ("mean_reward", "mean reward per step"),
    ("episode/length", "episode length (steps)"),
    ("episode/survived", "survival (fraction of finished episodes)"),
    ("episode/lin_vel_err", "lin. velocity error (m/s)"),
    ("lr_mean", "learning rate (mean over minibatches)"),
    ("kl", "KL(old || new), mean over minibatches"),
)


def plot_run(run_dir: Path, out: Path | None = None) -> Path:
    """Write the learning-curve PNG of one run; returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_metrics(run_dir / "metrics.jsonl")
    its = [r["iteration"] for r in rows]
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), constrained_layout=True)
    for ax, (key, title) in zip(axes.flat, PANELS):
        pts = [(i, r[key]) for i, r in zip(its, rows) if r.get(key) is not None]
        if pts:
            ax.plot(*zip(*pts), lw=1.5)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("PPO iteration")
        ax.grid(alpha=0.3)
        if key in ("lr_mean", "kl"):
            ax.set_yscale("log")
    fig.suptitle(f"{run_dir}  ({rows[-1]['frames']:,} frames)", fontsize=10)
    out = out or run_dir / "learning_curve.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m blinddex.plot", description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="run directory (holds metrics.jsonl)")
    parser.add_argument("--out", type=Path, default=None, help="PNG path (default <run>/learning_curve.png)")
    args = parser.parse_args(argv)
    if not (args.run / "metrics.jsonl").is_file():
        print(f"error: {args.run} has no metrics.jsonl", file=sys.stderr)
        sys.exit(2)
    print(f"learning curve: {plot_run(args.run, args.out)}")


if __name__ == "__main__":
    main()
