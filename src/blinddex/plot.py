"""Plot a run's learning curve from metrics.jsonl into <run>/learning_curve.png.

    python -m blinddex.plot runs/<task>/<variant>/seed0 [--out curve.png]
"""

from __future__ import annotations

import sys
from pathlib import Path

from blinddex.runs import read_metrics
from blinddex.config import ArgumentParser, key_value_args
from blinddex.errors import BlindDexError, exit_on_user_error

# panels of a run whose config names no known task (the task's own `plot_panels` otherwise)
DEFAULT_PANELS = (
    ("mean_reward", "mean reward per step"),
    ("episode/length", "episode length (steps)"),
    ("episode/ended_by/", "why episodes ended (fraction)"),
    ("estimator/err", "estimator error (standardized MSE)"),
    ("lr_mean", "learning rate (mean over minibatches)"),
    ("kl", "KL(old || new), mean over minibatches"),
)


def panels_of(cfg: dict | None) -> tuple[tuple[str, str], ...]:
    """The learning-curve panels of a run: its task's, or the defaults."""
    from blinddex.envs.registry import all_tasks

    task = all_tasks().get(str((cfg or {}).get("task", {}).get("name")))
    return task.plot_panels if task is not None and task.plot_panels else DEFAULT_PANELS


def plot_run(run_dir: Path, out: Path | None = None) -> Path:
    """Write the learning-curve PNG of one run; returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import yaml

    path = run_dir / "metrics.jsonl"
    try:
        rows = read_metrics(path)
    except (OSError, ValueError) as exc:
        raise BlindDexError(f"cannot plot {run_dir}: {path} is missing or unreadable ({exc})") from None
    if not rows:
        raise BlindDexError(f"cannot plot {run_dir}: {path} holds no iterations yet")
    its = [r["iteration"] for r in rows]
    cfg_path = run_dir / "config.yaml"
    cfg = yaml.safe_load(cfg_path.read_text()) if cfg_path.is_file() else None
    panels = panels_of(cfg)
    if any(r.get("dagger/action_err") is not None for r in rows):  # a DAgger student: its imitation error
        panels = tuple(p if p[0] != "lr_mean" else ("dagger/action_err", "student-teacher action MSE")
                       for p in panels)
    cols = (len(panels) + 1) // 2
    fig, axes = plt.subplots(2, cols, figsize=(4.3 * cols, 6.5), constrained_layout=True)
    for ax, (key, title) in zip(axes.flat, panels):
        keys = sorted({k for r in rows for k in r if k.startswith(key)}) if key.endswith("/") else [key]
        for k in keys:
            pts = [(i, r[k]) for i, r in zip(its, rows) if r.get(k) is not None]
            if pts:
                ax.plot(*zip(*pts), lw=1.5, label=k[len(key):] if key.endswith("/") else None)
        if key.endswith("/") and keys:
            ax.legend(fontsize=7)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("PPO iteration")
        ax.grid(alpha=0.3)
        if key in ("lr_mean", "kl", "dagger/action_err"):
            ax.set_yscale("log")
    label = ((cfg or {}).get("variant") or {}).get("label")
    fig.suptitle(f"{run_dir}{f'  [{label}]' if label else ''}  ({rows[-1]['frames']:,} frames)", fontsize=10)
    out = out or run_dir / "learning_curve.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    parser = ArgumentParser(prog="python -m blinddex.plot", description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="run directory (holds metrics.jsonl)")
    parser.add_argument("--out", type=Path, default=None, help="PNG path (default <run>/learning_curve.png)")
    args = parser.parse_args(key_value_args(argv, ('run',)))
    if not (args.run / "metrics.jsonl").is_file():
        print(f"error: {args.run} has no metrics.jsonl", file=sys.stderr)
        sys.exit(2)
    print(f"learning curve: {plot_run(args.run, args.out)}")


if __name__ == "__main__":
    main()
