"""The paper's figures from runs: estimator error against time since first contact, and learning curves.

    python -m blinddex.figures runs                 # -> runs/figures/<task>_contact_timing.png, <task>_learning.png
    python -m blinddex.figures runs --out figs --task <task>
    python -m blinddex.figures root=runs out=figs task=<task>      # the same keys as key=value; --help lists them

Contact timing (from each run's eval_steps.npz): the estimator's error of the task's first target group (e.g.
the ball position, cm) against the time since the robot first touched the object, in 20 ms bins; one line per
variant: the mean over all episodes of all seeds, with the 25-75 % band across those episodes. Episodes that
never touch the object are left out (they have no contact time).

Learning curves (from each run's metrics.jsonl): per variant, the mean over seeds per iteration, with ± one
standard deviation over seeds shaded.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from blinddex import cli
from blinddex.errors import ConfigError, exit_on_user_error


def learning_keys(task: str) -> list[str]:
    """The metrics of a task's learning figure (`Task.figure_keys`; the generic ones for an unknown task)."""
    from blinddex.envs.registry import all_tasks
    from blinddex.envs.task import Task

    return list(all_tasks().get(task, Task).figure_keys)


def _runs(root: Path) -> list[tuple[str, str, int, Path]]:
    """(task, variant, seed, run dir) of every current run directory under root (it has a config.yaml)."""
    from blinddex.tables import is_backup

    out = []
    for cfg_path in sorted(Path(root).rglob("config.yaml")):
        if is_backup(cfg_path.relative_to(root)):  # moved aside by force=true
            continue
        try:
            cfg = yaml.safe_load(cfg_path.read_text(encoding="utf-8"))
            out.append((str(cfg["task"]["name"]), str(cfg["variant"]["name"]), int(cfg["seed"]), cfg_path.parent))
        except (OSError, ValueError, KeyError, TypeError, yaml.YAMLError):
            continue  # not a run directory (or unreadable): tables lists those
    return out


def _evaluation_counts(run: Path) -> bool:
    """The run's evaluation is one `tables` counts: not an evaluation of an unfinished run (`runs.run_finished`,
    the one rule); a run without eval.json is not judged here (its step record is what the figure reads)."""
    from blinddex.runs import read_evaluation, run_finished

    return read_evaluation(run) is None or run_finished(run)


def contact_timing(root: Path, task: str, out: Path, window: tuple[float, float] = (-1.0, 3.0),
                   bin_s: float = 0.02) -> Path | None:
    """The contact-timing figure of one task; None when no run of it has a step record with contacts."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    err_key = None
    for t, variant, _, run in _runs(root):
        path = run / "eval_steps.npz"
        if t != task or not path.is_file() or not _evaluation_counts(run):
            continue
        with np.load(path) as data:
            keys = [k for k in data.files if k.startswith("err_")]
            if not keys:
                continue
            err_key = err_key or keys[0]
            since = data["since_contact"].astype(np.float64)
            err = data[err_key].astype(np.float64)
        ok = ~np.isnan(since) & (since >= window[0]) & (since <= window[1])
        series.setdefault(variant, []).append((since[ok], err[ok]))
    if not any(len(s) for pairs in series.values() for s, _ in pairs):
        return None
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    edges = np.arange(window[0], window[1] + bin_s, bin_s)
    for variant, pairs in sorted(series.items()):
        since = np.concatenate([s for s, _ in pairs])
        err = np.concatenate([e for _, e in pairs])
        idx = np.digitize(since, edges) - 1
        x, mean, lo, hi = [], [], [], []
        for b in range(len(edges) - 1):
            e = err[idx == b]
            if len(e) >= 5:  # too few episodes reach this time: no point
                x.append(edges[b] + bin_s / 2)
                mean.append(e.mean())
                lo.append(np.percentile(e, 25))
                hi.append(np.percentile(e, 75))
        if x:
            line, = ax.plot(x, mean, label=f"{variant} ({len(pairs)} seed{'s' if len(pairs) > 1 else ''})")
            ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.2)
    if not ax.lines:  # no bin has enough episodes that touched the object
        plt.close(fig)
        return None
    ax.axvline(0.0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("time since first contact (s)")
    ax.set_ylabel(err_key.removeprefix("err_").replace("_", " ") if err_key else "error")
    ax.set_title(f"{task}: estimator error around first contact (mean, 25-75 % band)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def learning_curves(root: Path, task: str, out: Path) -> Path | None:
    """Mean ± std over seeds per iteration of the task's training metrics, one line per variant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = learning_keys(task)
    curves: dict[str, list[dict[str, dict[int, float]]]] = {}
    for t, variant, _, run in _runs(root):
        path = run / "metrics.jsonl"
        if t != task or not path.is_file():
            continue
        per_key: dict[str, dict[int, float]] = {k: {} for k in keys}
        for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
            try:
                row = json.loads(line)
            except ValueError:
                continue  # a line cut by a kill
            for k in keys:
                if row.get(k) is not None:
                    per_key[k][int(row["iteration"])] = float(row[k])
        curves.setdefault(variant, []).append(per_key)
    if not curves:
        return None
    fig, axes = plt.subplots(1, len(keys), figsize=(3.4 * len(keys), 3.0), squeeze=False)
    for ax, key in zip(axes[0], keys):
        for variant, runs in sorted(curves.items()):
            its = sorted(set().union(*(r[key].keys() for r in runs)))
            if not its:
                continue
            values = np.array([[r[key].get(i, np.nan) for i in its] for r in runs])
            mean = np.nanmean(values, axis=0)
            std = np.nanstd(values, axis=0, ddof=1) if len(runs) > 1 else np.zeros_like(mean)
            line, = ax.plot(its, mean, label=f"{variant} (n={len(runs)})")
            ax.fill_between(its, mean - std, mean + std, color=line.get_color(), alpha=0.2)
        ax.set_title(key, fontsize=9)
        ax.set_xlabel("iteration")
        if key.startswith("estimator/"):
            ax.set_yscale("log")  # the first iterations' error (~20x the trained one) would flatten a linear axis
    if axes[0][0].get_legend_handles_labels()[0]:
        axes[0][0].legend(fontsize=7)
    fig.suptitle(f"{task}: learning curves (mean ± std over seeds)", fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def build(root: Path, out_dir: Path, task: str | None = None) -> list[Path]:
    tasks = sorted({t for t, *_ in _runs(root)}) if task is None else [task]
    written = []
    for t in tasks:
        for fn, name in ((contact_timing, "contact_timing"), (learning_curves, "learning")):
            path = fn(root, t, out_dir / f"{t}_{name}.png")
            if path is not None:
                written.append(path)
    return written


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    args = cli.parse(
        argv, "python -m blinddex.figures", __doc__,
        cli.Key("root", type=Path, positional=True, required=True, help="runs root"),
        cli.Key("out", None, "output directory (default: <root>/figures)", type=Path),
        cli.Key("task", None, "one task's figures only (default: every task found)"))
    if not args.root.is_dir():
        raise ConfigError(f"runs root {args.root} is not a directory")
    written = build(args.root, args.out or args.root / "figures", args.task)
    if not written:
        print(f"no runs with metrics or step records under {args.root}")
    for path in written:
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
