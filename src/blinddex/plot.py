"""Plot a run's learning curve from metrics.jsonl into <run>/learning_curve.png, or print it as a table.

    python -m blinddex.plot runs/<task>/<variant>/seed0 [--out curve.png]
    python -m blinddex.plot runs/<task>/<variant>/seed0 --table [--every 100] [--window 25]
    python -m blinddex.plot RUN_A RUN_B [...] --out ab.png     # several runs: one comparison figure
    python -m blinddex.plot run=RUN table=true every=100       # the same keys as key=value; --help lists them

    python -m blinddex.plot RUN_A RUN_B [...] probe=true window=20         # one row per run, last 20 iterations

`--table` prints, every `--every` iterations, the episode-weighted rolling means (over `--window` iterations)
of the training episodes' length, survival and the task's metrics, with the frames and the minutes spent
(summed collection + update time of the iterations: checkpoints, evaluations and pauses are not counted),
and the first iteration at which rolling survival (and success, for a task with one) reaches 50 % and 90 %.
`probe=true` prints one row per run: the means over its last `window` iterations (up to `upto`) of the length,
the task's metrics and the share of episodes each termination ended.

With several runs (an A/B of a recipe change, seeds side by side), one figure overlays their rolling means
against frames, each run labelled by the config values in which it differs from the others (`algo.adaptive_from=400`)
and its 50 % / 90 % survival milestones; `--table` prints each run's table under its label.
"""

from __future__ import annotations

import sys
from pathlib import Path

from blinddex import cli
from blinddex.errors import BlindDexError, ConfigError, exit_on_user_error
from blinddex.runs import _flat

FIGURE_SUFFIXES = (".png", ".pdf", ".svg")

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

    task = all_tasks().get(str(((cfg or {}).get("task") or {}).get("name")))
    return task.plot_panels if task is not None and task.plot_panels else DEFAULT_PANELS


def rolling_mean(rows: list[dict], key: str, window: int = 25) -> list[float | None]:
    """Per iteration: the mean of `key` over the episodes that finished in the last `window` iterations, each
    iteration's value weighted by its number of finished episodes (`episodes`); None where none finished."""
    out: list[float | None] = []
    for i in range(len(rows)):
        num = den = 0.0
        for r in rows[max(0, i - window + 1) : i + 1]:
            n, v = float(r.get("episodes") or 0), r.get(key)
            if n > 0 and v is not None:
                num, den = num + n * float(v), den + n
        out.append(num / den if den else None)
    return out


def minutes_spent(rows: list[dict]) -> list[float]:
    """Cumulative minutes of collection + update time at each iteration (no checkpoints, evaluations, pauses)."""
    total, out = 0.0, []
    for r in rows:
        total += float(r.get("collect_s") or 0.0) + float(r.get("update_s") or 0.0)
        out.append(total / 60.0)
    return out


def first_reaching(rows: list[dict], key: str = "episode/survived", threshold: float = 0.5,
                   window: int = 25) -> dict:
    """The first iteration whose rolling mean of `key` is >= `threshold`: {iteration, frames, minutes}; when none
    is, {iteration: None, best, best_iteration}."""
    rolled, minutes = rolling_mean(rows, key, window), minutes_spent(rows)
    for i, v in enumerate(rolled):
        if v is not None and v >= threshold:
            return {"iteration": rows[i]["iteration"], "frames": rows[i]["frames"], "minutes": minutes[i]}
    seen = [(v, i) for i, v in enumerate(rolled) if v is not None]
    if not seen:
        return {"iteration": None, "best": None, "best_iteration": None}
    best, i = max(seen, key=lambda t: t[0])
    return {"iteration": None, "best": best, "best_iteration": rows[i]["iteration"]}


def curve_table(rows: list[dict], cfg: dict | None, every: int = 100, window: int = 25) -> str:
    """The learning curve as a markdown table, then the 50 % / 90 % survival milestones (see module doc)."""
    from blinddex.envs.registry import all_tasks

    task = all_tasks().get(str(((cfg or {}).get("task") or {}).get("name")))
    metrics = [f"episode/{m}" for m in (*(task.metric_names if task else ()), *(task.success_metrics if task else ()))]
    cols = [("episode/length", "episode length", 1.0, "{:.0f}"), ("episode/survived", "survived (%)", 100.0, "{:.1f}")]
    cols += [(k, k[len("episode/"):] + (" (%)" if k.endswith("success") else ""),
              100.0 if k.endswith("success") else 1.0, "{:.1f}" if k.endswith("success") else "{:.3f}") for k in metrics]
    rolled = {k: rolling_mean(rows, k, window) for k, *_ in cols}
    minutes = minutes_spent(rows)
    curricula = sorted({k for r in rows for k in r if k.startswith("curriculum/")})
    head = ["iteration", "frames (M)", "minutes", *(c[1] for c in cols), *(c[len("curriculum/"):] for c in curricula)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for i, r in enumerate(rows):
        if r["iteration"] % every and i != len(rows) - 1:
            continue
        cells = [str(r["iteration"]), f"{r['frames'] / 1e6:.2f}", f"{minutes[i]:.0f}"]
        for k, _, scale, fmt in cols:
            v = rolled[k][i]
            cells.append("–" if v is None else fmt.format(scale * v))
        cells += [f"{float(r[c]):.2f}" if r.get(c) is not None else "–" for c in curricula]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append(f"(episode-weighted rolling means over {window} iterations of the training episodes; minutes = "
                 "summed collection + update time)")
    milestones = [("episode/survived", "survival")]
    if any("episode/success" in r for r in rows):
        milestones.append(("episode/success", "success"))
    for key, what in milestones:
        for th in (0.5, 0.9):
            hit = first_reaching(rows, key, th, window)
            if hit["iteration"] is not None:
                lines.append(f"first reaches {th:.0%} {what}: iteration {hit['iteration']}, "
                             f"{hit['frames'] / 1e6:.2f} M frames, {hit['minutes']:.0f} min")
            elif hit["best"] is not None:
                lines.append(f"first reaches {th:.0%} {what}: not reached (best {hit['best']:.1%} at iteration "
                             f"{hit['best_iteration']})")
            else:
                lines.append(f"first reaches {th:.0%} {what}: not reached (no episode finished)")
    return "\n".join(lines)


def window_mean(rows: list[dict], key: str, last: int) -> float | None:
    """The episode-weighted mean of `key` over the episodes that finished in the last `last` iterations of
    `rows` (None where none did)."""
    rolled = rolling_mean(rows[-last:], key, last)
    return rolled[-1] if rolled else None


def probe_table(runs: list[tuple[list[dict], dict | None]], labels: list[str], last: int = 20,
                upto: int | None = None) -> str:
    """Several runs side by side, one row each: the episode-weighted means over the training episodes that
    finished in iterations (upto - last, upto] (upto: the last iteration all runs reached) of the episode
    length, the task's success and per-step metrics, the contact time where the task logs one, and the share
    of episodes each termination ended (`ended_by/*`, %; `time_out` is the rest)."""
    if upto is None:
        upto = min(rows[-1]["iteration"] for rows, _ in runs if rows)
    cut = [[r for r in rows if r["iteration"] <= upto] for rows, _ in runs]
    keys = ["episode/length"]
    for k in ("episode/success", "episode/survived", "episode/contact_time"):
        if any(k in r for rows in cut for r in rows):
            keys.append(k)
    for rows, cfg in runs:
        keys += [k for k, *_ in compare_keys(cfg) if k not in keys and any(k in r for r in rows)]
    ended = sorted({k for rows in cut for r in rows for k in r if k.startswith("episode/ended_by/")})
    ended = [k for k in ended if any(float(r.get(k) or 0.0) > 0 for rows in cut for r in rows)]
    pct = ("episode/success", "episode/survived")
    head = ["run", "iterations", "frames (M)", "minutes", *(k[len("episode/"):] + (" (%)" if k in pct else "")
                                                           for k in keys),
            *(k[len("episode/ended_by/"):] + " (%)" for k in ended)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for rows, label in zip(cut, labels):
        if not rows:
            lines.append("| " + " | ".join([label] + ["–"] * (len(head) - 1)) + " |")
            continue
        cells = [label, f"{rows[-1]['iteration'] - min(last, len(rows)) + 1}–{rows[-1]['iteration']}",
                 f"{rows[-1]['frames'] / 1e6:.2f}", f"{minutes_spent(rows)[-1]:.0f}"]
        for k in keys:
            v = window_mean(rows, k, last)
            cells.append("–" if v is None else f"{100 * v:.1f}" if k in pct else
                         f"{v:.0f}" if k == "episode/length" else f"{v:.3f}")
        for k in ended:
            v = window_mean(rows, k, last)
            cells.append("–" if v is None else f"{100 * v:.1f}")
        lines.append("| " + " | ".join(cells) + " |")
    lines.append(f"(episode-weighted means over the training episodes that finished in each run's last {last} "
                 f"iterations up to {upto}; minutes = summed collection + update time)")
    return "\n".join(lines)


# config keys that differ between runs without changing what they learn (a prefix ending in "." covers a group)
_LABEL_IGNORED = ("runs_root", "run_dir", "force", "device", "device_resolved", "logger.", "eval.", "env.nthread",
                  "train.iterations", "train.checkpoint_every", "train.torch_threads", "train.video_every",
                  "train.video_seconds", "train.precision_resolved", "init_from_resolved.path",
                  "history")  # the record of resumes and forks: what they changed differs in its own keys


def _ignored(key: str) -> bool:
    return any(key.startswith(p) if p.endswith(".") else key == p for p in _LABEL_IGNORED)


def run_labels(cfgs: list[dict | None], names: list[str]) -> list[str]:
    """A label per run: the config values (dotted keys) in which it differs from the other runs, e.g.
    "algo.adaptive_from=400". Left out: bookkeeping keys (paths, logging, threads, evaluation, the planned
    iterations), keys that some configs lack (written before the key existed), and a task's or variant's other
    keys where its name differs. Where nothing else differs, or a run has no config.yaml, the run's name."""
    flats = [_flat(c) if c else None for c in cfgs]
    if len(flats) < 2 or any(f is None for f in flats):
        return list(names)
    common = set.intersection(*(set(f) for f in flats))
    differ = [k for k in sorted(common) if not _ignored(k) and len({repr(f[k]) for f in flats}) > 1]
    for group in ("task", "variant"):
        if f"{group}.name" in differ:
            differ = [k for k in differ if not k.startswith(group + ".") or k == f"{group}.name"]
    labels = [", ".join(f"{k}={f[k]}" for k in differ) or name for f, name in zip(flats, names)]
    return labels if len(set(labels)) == len(labels) else [f"{n}: {lab}" for n, lab in zip(names, labels)]


def compare_keys(cfg: dict | None) -> list[tuple[str, str, float]]:
    """(metrics key, panel title, scale) of a comparison: episode length, survival, the task's metrics."""
    from blinddex.envs.registry import all_tasks

    task = all_tasks().get(str(((cfg or {}).get("task") or {}).get("name")))
    keys = [("episode/length", "episode length (steps)", 1.0), ("episode/survived", "survived (%)", 100.0)]
    for m in (*(task.metric_names if task else ()), *(task.success_metrics if task else ())):
        keys.append((f"episode/{m}", m + (" (%)" if m.endswith("success") else ""),
                     100.0 if m.endswith("success") else 1.0))
    return keys


def _save(fig, out: Path, what: str) -> Path:
    """Write figure `fig` to `out` (its directory made) and close it; a write error is one line naming `what`."""
    import matplotlib.pyplot as plt

    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, dpi=110)
    except OSError as exc:
        raise BlindDexError(f"cannot write {what} {out}: {exc.strerror or exc}; pass out=<file>") from None
    finally:
        plt.close(fig)
    return out


def compare_runs(run_dirs: list[Path], out: Path, window: int = 25) -> Path:
    """One figure overlaying several runs: the episode-weighted rolling means (`window` iterations) of every
    run's `compare_keys` and the learning rate and KL, against frames. Run i is drawn in colour Ci in every panel;
    the legend below the panels names each run by `run_labels` and its first 50 % / 90 % rolling survival.
    Returns `out`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    runs = [_load_run(r) for r in run_dirs]
    labels = run_labels([c for _, c in runs], [str(r) for r in run_dirs])
    keys: list[tuple[str, str, float]] = []
    for _, cfg in runs:  # the union over the runs, in first-seen order (runs of different tasks)
        keys += [k for k in compare_keys(cfg) if k not in keys]
    keys += [("lr_mean", "learning rate", 1.0), ("kl", "KL per update", 1.0)]
    cols = (len(keys) + 1) // 2
    fig, axes = plt.subplots(2, cols, figsize=(4.6 * cols, 7.0 + 0.22 * len(runs)), squeeze=False)
    handles = []
    for i, ((rows, _), label) in enumerate(zip(runs, labels)):
        color = f"C{i % 10}"
        frames = [r["frames"] / 1e6 for r in rows]
        if any(r.get("episodes") for r in rows):
            marks = []
            for th in (0.5, 0.9):
                hit = first_reaching(rows, "episode/survived", th, window)
                marks.append(f"it {hit['iteration']}" if hit["iteration"] is not None else "–")
            note = f"rolling survival 50 % / 90 % first at {marks[0]} / {marks[1]}"
        else:
            note = "no finished episodes"
        handles.append(Line2D([], [], color=color, lw=1.5, label=f"{label}  ({note})"))
        for ax, (key, _, scale) in zip(axes.flat, keys):
            vals = rolling_mean(rows, key, window) if key.startswith("episode/") else [r.get(key) for r in rows]
            pts = [(x, scale * v) for x, v in zip(frames, vals) if v is not None]
            if pts:
                ax.plot(*zip(*pts), lw=1.3, color=color)
    for ax, (key, title, _) in zip(axes.flat, keys):
        ax.set_title(title + (f" (rolling {window} its)" if key.startswith("episode/") else ""), fontsize=10)
        ax.set_xlabel("frames (M)")
        ax.grid(alpha=0.3)
        if key in ("lr_mean", "kl") and ax.lines:
            ax.set_yscale("log")
    for ax in axes.flat[len(keys):]:
        ax.axis("off")
    fig.suptitle(f"{len(runs)} runs compared", fontsize=10)
    fig.legend(handles=handles, loc="lower center", fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.03 * len(runs) + 0.01, 1, 1))
    return _save(fig, out, "the comparison")


def _load_run(run_dir: Path) -> tuple[list[dict], dict | None]:
    """A run's metrics rows and its config (None without config.yaml); one clear error if it has no rows. A
    cut last line (a writer killed mid-line) is skipped, as resume does; a bad line elsewhere is named."""
    import json

    import yaml

    path = run_dir / "metrics.jsonl"
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise BlindDexError(f"cannot plot {run_dir}: {path} is unreadable ({exc})") from None
    except UnicodeDecodeError as exc:
        raise BlindDexError(f"cannot plot {run_dir}: {path} is not UTF-8 text (byte {exc.start}); blinddex writes "
                            f"JSON lines in UTF-8") from None
    rows = []
    numbered = [(n, line) for n, line in enumerate(lines, 1) if line.strip()]
    for k, (n, line) in enumerate(numbered):
        try:
            row = json.loads(line)
        except ValueError as exc:
            if k == len(numbered) - 1:
                print(f"warning: {path}: skipping its cut last line {n}", file=sys.stderr)
                continue
            raise BlindDexError(f"cannot plot {run_dir}: line {n} of {path} is not JSON ({exc})") from None
        problem = _row_problem(row)
        if problem:
            raise BlindDexError(f"cannot plot {run_dir}: line {n} of {path} {problem}")
        rows.append(row)
    if not rows:
        raise BlindDexError(f"cannot plot {run_dir}: {path} holds no iterations yet")
    cfg_path = run_dir / "config.yaml"
    try:
        cfg = yaml.safe_load(cfg_path.read_text(encoding="utf-8")) if cfg_path.is_file() else None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise BlindDexError(f"cannot plot {run_dir}: {cfg_path} is not valid YAML text "
                            f"({' '.join(str(exc).split())[:200]})") from None
    except OSError as exc:
        raise BlindDexError(f"cannot plot {run_dir}: {cfg_path} is unreadable ({exc})") from None
    return rows, (cfg if isinstance(cfg, dict) else None)


def _row_problem(row) -> str | None:
    """What is wrong with a metrics row (None: a row of an iteration, as the training writes it)."""
    if not isinstance(row, dict):
        return f"is a JSON {type(row).__name__}, not an object of one iteration's metrics"
    for key in ("iteration", "frames"):
        value = row.get(key)
        if isinstance(value, bool) or not isinstance(value, int):
            return f"has no integer {key!r} (every iteration's row has 'iteration' and 'frames')"
    return None


def run_name(run_dir: Path) -> str:
    """How a figure names a run: its path relative to the working directory when it lies inside it, else its last
    three parts (`<task>/<variant>/<seed dir>`) after "…/", so that a published figure carries no machine's path."""
    path = Path(run_dir)
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return "…/" + "/".join(path.resolve().parts[-3:])


def plot_run(run_dir: Path, out: Path | None = None) -> Path:
    """Write the learning-curve PNG of one run; returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows, cfg = _load_run(run_dir)
    its = [r["iteration"] for r in rows]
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
    fig.suptitle(f"{run_name(run_dir)}{f'  [{label}]' if label else ''}  ({rows[-1]['frames']:,} frames)",
                 fontsize=10)
    out = out or run_dir / "learning_curve.png"
    return _save(fig, out, "the learning curve")


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    args = cli.parse(
        argv, "python -m blinddex.plot", __doc__,
        cli.Key("run", type=Path, nargs="+", positional=True,
                help="run directory (holds metrics.jsonl); several: one comparison figure"),
        cli.Key("out", None, "PNG path (default: <run>/learning_curve.png; with several runs ./compare.png)", type=Path),
        cli.Key("table", False, "print the curve as a markdown table with the 50 %% / 90 %% survival milestones "
                                "instead of plotting", switch=True),
        cli.Key("every", 100, "table: one row every N iterations", type=cli.positive(int)),
        cli.Key("probe", False, "print one row per run (probes of a recipe side by side): the means over each "
                                "run's last `window` iterations up to `upto` of the episode length, the task's "
                                "metrics and why episodes ended", switch=True),
        cli.Key("upto", None, "probe: the last iteration of the window (default: the last one every run reached)",
                type=cli.positive(int)),
        cli.Key("window", 25, "iterations in each rolling mean of the table, of a comparison and of a probe row",
                type=cli.positive(int)))
    missing = [str(r) for r in args.run if not (r / "metrics.jsonl").is_file()]
    if missing:
        raise ConfigError(f"no metrics.jsonl in {', '.join(missing)} (not a run directory)")
    twice = sorted({str(r) for r in args.run if sum(q.resolve() == r.resolve() for q in args.run) > 1})
    if twice:
        raise ConfigError(f"run {', '.join(twice)} given more than once")
    if args.probe:
        runs = [_load_run(r) for r in args.run]
        labels = run_labels([c for _, c in runs], [str(r) for r in args.run])
        cli.echo(probe_table(runs, labels, args.window, args.upto))
        return
    if args.table:
        runs = [_load_run(r) for r in args.run]
        labels = run_labels([c for _, c in runs], [str(r) for r in args.run])
        for (rows, cfg), label in zip(runs, labels):
            if len(runs) > 1:
                cli.echo(f"\n## {label}\n")
            cli.echo(curve_table(rows, cfg, args.every, args.window))
        return
    # where the figure goes is writable before anything is read or drawn (a read-only run: pass out=)
    default = Path("compare.png") if len(args.run) > 1 else args.run[0] / "learning_curve.png"
    cli.check_output(args.out or default, "out", suffixes=FIGURE_SUFFIXES)
    if len(args.run) > 1:
        print(f"comparison: {compare_runs(args.run, args.out or Path('compare.png'), args.window)}")
        return
    print(f"learning curve: {plot_run(args.run[0], args.out)}")


if __name__ == "__main__":
    main()
