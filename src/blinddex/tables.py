"""The paper's tables from evaluated runs: mean ± std over seeds, the best seed, the paper's values beside.

    python -m blinddex.tables runs                       # every table with at least one run, as Markdown
    python -m blinddex.tables runs task=football format=latex
    python -m blinddex.tables runs format=csv seeds=0-4
    python -m blinddex.tables docs/results               # the README's results table
    python -m blinddex.tables docs/results keep=runs/football/privileged/seed0   # report a finished run

Every `eval.json` under ROOT is one run (its task, variant and seed are read from it). Runs are grouped by
(task, variant) and shown in the paper's row order. "± std" is the sample standard deviation over seeds
(ddof = 1; shown as ± n/a for a single seed). The best seed is the one with the highest `best_by` metric
(success; ties go to the lowest seed), and every "best" column is that seed's value, as in the paper. The paper's published values
(`paper_tables.yaml`) are printed beside ours. Missing seeds (of `--seeds`) and unfinished runs are listed under
the table: a run directory without eval.json, and one whose eval.json evaluates a checkpoint before its
`train.iterations` (`evaluate` between a preemption and the resume: `"run_finished": false`), which is left out
of the table (`runs.run_finished`, the rule train and sweeps use); every eval.json no table uses (unreadable, or
of a task without a paper table) is listed at the end, with the reason.

Every file is read as UTF-8 whatever the locale; the output is written in what the stream can encode ("±" becomes
"+-" on an ASCII terminal).

A results tree (`docs/results`) holds, per reported run, its `config.yaml`, `git.txt` and `eval.json` under
`<task>/<variant>/seed<k>/` (and `training.json`: frames, hours, date, CPU; `keep=RUN` copies a run there), and
`documented.yaml`: rows known only from the docs pages (task, variant, seed, metrics, frames, hours, date, commit,
CPU, page), printed marked "documented only" until a run directory of the same task, variant and seed replaces
them. Frames and hours (collection + update) are shown where any row of a table has them.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from blinddex import cli
from blinddex.errors import ConfigError, exit_on_user_error
from blinddex.runs import evaluation_finished, unfinished_evaluation_note

PAPER_TABLES = Path(__file__).with_name("paper_tables.yaml")
DOCUMENTED = "documented.yaml"  # in a results root: rows known only from the docs pages
TRAINING = "training.json"  # in a kept run directory: frames, hours, date and CPU of its training
DOCUMENTED_KEYS = ("task", "variant", "seed", "metrics", "frames", "hours", "date", "commit", "cpu", "page")


def paper_tables() -> dict[str, Any]:
    """The paper's tables as data (see paper_tables.yaml)."""
    return yaml.safe_load(PAPER_TABLES.read_text(encoding="utf-8"))


@dataclass
class Scan:
    """What a runs root holds: one row per evaluated run, and what could not be used."""

    runs: pd.DataFrame
    unfinished: list[Path] = field(default_factory=list)  # run directories without eval.json
    unreadable: list[tuple[Path, str]] = field(default_factory=list)
    # run directories whose eval.json is of an unfinished training: (path, task, 'evaluates iteration 9 of 30')
    partial: list[tuple[Path, str, str]] = field(default_factory=list)


def is_backup(path: Path) -> bool:
    """A run moved aside by force=true (<dir>.old-<time>), or anything inside one: not a current run."""
    return any(".old-" in part for part in Path(path).parts)


def scan(root: Path) -> Scan:
    """Find every run under `root`: eval.json files (read), and run directories without one (unfinished).
    Runs moved aside by force=true (`<dir>.old-<time>`) are left out."""
    root = Path(root)
    rows, unreadable, partial = [], [], []
    for path in sorted(p for p in root.rglob("eval.json") if not is_backup(p.relative_to(root))):
        try:
            ev = json.loads(path.read_text(encoding="utf-8"))
            if not isinstance(ev, dict) or not isinstance(ev.get("metrics"), dict):
                raise ValueError("not an eval.json: it needs a 'metrics' mapping")
            row = {"task": str(ev["task"]), "variant": str(ev["variant"]), "seed": int(ev["seed"]),
                   "episodes": int(ev["episodes"]), "run": str(path.parent)}
            row.update({k: (math.nan if v is None else float(v)) for k, v in ev["metrics"].items()})
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
            unreadable.append((path, " ".join(f"{type(exc).__name__}: {exc}".split())))
            continue
        cfg = _config(path.parent)
        if evaluation_finished(ev, cfg) is False:  # not a result: its training goes on
            total = ev.get("iterations", ((cfg or {}).get("train") or {}).get("iterations"))
            partial.append((path.parent, row["task"], unfinished_evaluation_note({**ev, "iterations": total})))
            continue
        row.update(run_facts(path.parent, ev))
        rows.append(row)
    finished = {Path(r["run"]) for r in rows} | {p.parent for p, _ in unreadable} | {p for p, _, _ in partial}
    unfinished = sorted(p.parent for p in root.rglob("config.yaml")
                        if p.parent not in finished and (p.parent / "metrics.jsonl").exists()
                        and not is_backup(p.relative_to(root)))
    have = {(r["task"], r["variant"], r["seed"]) for r in rows}
    rows += [r for r in documented_rows(root / DOCUMENTED) if (r["task"], r["variant"], r["seed"]) not in have]
    return Scan(pd.DataFrame(rows), unfinished, unreadable, partial)


def _config(run: Path) -> dict[str, Any] | None:
    """A run directory's config.yaml as a mapping, None if it is absent or unreadable (tables never fails on it)."""
    try:
        cfg = yaml.safe_load((run / "config.yaml").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return None
    return cfg if isinstance(cfg, dict) else None


def decimals(value: Any) -> int:
    """How many decimals a number was written with (0.035 -> 3, 97.9 -> 1, 0.0 -> 1, 0 -> 0)."""
    text = repr(float(value)) if not isinstance(value, int) else str(value)
    if "e" in text or "E" in text:
        return 6
    return len(text.split(".")[1]) if "." in text else 0


def documented_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of `documented.yaml` (none if the file is absent), each marked `source: documented`. A malformed
    file or row is a ConfigError naming the file, the row and what is wrong."""
    if not path.is_file():
        return []
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: not readable as yaml ({' '.join(str(exc).split())})") from None
    entries = (data or {}).get("rows") if isinstance(data, dict) else None
    if not isinstance(entries, list):
        raise ConfigError(f"{path}: expected a mapping with a 'rows' list of {', '.join(DOCUMENTED_KEYS)}")
    out, seen = [], set()
    for i, entry in enumerate(entries):
        where = f"{path} row {i + 1}"
        if not isinstance(entry, dict):
            raise ConfigError(f"{where}: expected a mapping of {', '.join(DOCUMENTED_KEYS)}")
        missing = [k for k in DOCUMENTED_KEYS if k not in entry]
        unknown = sorted(set(entry) - set(DOCUMENTED_KEYS) - {"note"})
        if missing or unknown:
            raise ConfigError(f"{where}: " + "; ".join(
                ([f"missing {', '.join(missing)}"] if missing else []) + ([f"unknown {', '.join(unknown)}"] if unknown else []))
                + f" (keys: {', '.join(DOCUMENTED_KEYS)}, note)")
        metrics = entry["metrics"]
        if not isinstance(metrics, dict) or not metrics or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in metrics.values()):
            raise ConfigError(f"{where}: metrics must map metric names to numbers")
        for key in ("seed", "frames"):
            if not isinstance(entry[key], int) or isinstance(entry[key], bool) or entry[key] < 0:
                raise ConfigError(f"{where}: {key} must be an integer >= 0, not {entry[key]!r}")
        if not isinstance(entry["hours"], (int, float)) or isinstance(entry["hours"], bool) or entry["hours"] < 0:
            raise ConfigError(f"{where}: hours must be a number >= 0, not {entry['hours']!r}")
        key = (str(entry["task"]), str(entry["variant"]), entry["seed"])
        tables = paper_tables()
        if key[0] not in tables or key[1] not in tables[key[0]]["rows"]:
            raise ConfigError(f"{where}: no paper table row for task {key[0]!r}, variant {key[1]!r} "
                              f"(tables: {', '.join(f'{t}: ' + '/'.join(tables[t]['rows']) for t in tables)})")
        if key in seen:
            raise ConfigError(f"{where}: a second row for task {key[0]}, variant {key[1]}, seed {key[2]}")
        seen.add(key)
        row = {"task": key[0], "variant": key[1], "seed": key[2], "episodes": None, "run": None,
               "source": "documented", "frames": int(entry["frames"]), "hours": float(entry["hours"]),
               "date": str(entry["date"]), "commit": str(entry["commit"]), "cpu": str(entry["cpu"]),
               "page": str(entry["page"])}
        for name, value in metrics.items():
            row[name] = float(value)
            row[f"{name}__decimals"] = decimals(value)
        out.append(row)
    return out


def run_facts(run: Path, ev: dict[str, Any]) -> dict[str, Any]:
    """Where and how a run directory's result was made: `source: run`, frames, hours, date, commit, CPU. Frames
    come from training.json, else from eval.json's iteration x the config's envs x steps per env; hours, date and
    CPU from training.json (None without it); the commit from git.txt."""
    facts: dict[str, Any] = {"source": "run", "frames": None, "hours": None, "date": None, "commit": None,
                             "cpu": None, "page": None}
    try:
        facts["commit"] = (run / "git.txt").read_text(encoding="utf-8").split()[0][:7] or None
    except (OSError, UnicodeDecodeError, IndexError):
        pass
    try:
        training = json.loads((run / TRAINING).read_text(encoding="utf-8"))
        if isinstance(training, dict):
            for key in ("frames", "hours", "date", "cpu"):
                if training.get(key) is not None:
                    facts[key] = training[key]
    except (OSError, UnicodeDecodeError, ValueError):
        pass
    if facts["frames"] is None:
        try:
            cfg = yaml.safe_load((run / "config.yaml").read_text(encoding="utf-8"))
            facts["frames"] = int(ev["iteration"]) * int(cfg["env"]["num_envs"]) * int(cfg["algo"]["steps_per_env"])
        except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError, ValueError):
            pass
    return facts


def cpu_name() -> str:
    """This machine's CPU as the docs name it: model, core count and whether it has bf16 matrix units."""
    model, flags = "unknown CPU", set()
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and model == "unknown CPU":
                model = " ".join(value.split())
            elif key.strip() == "flags" and not flags:
                flags = set(value.split())
    except OSError:
        pass
    import os

    bf16 = [f for f in ("amx_bf16", "avx512_bf16") if f in flags]
    units = f"bf16 units ({', '.join(bf16)})" if bf16 else "no bf16 units"
    return f"{model}, {os.cpu_count()} cores, {units}"


def _home_relative(path: Any, home: str) -> Any:
    """A path under the home directory as "~/...", so that no machine path is kept; anything else as it is."""
    if isinstance(path, str) and (path == home or path.startswith(home.rstrip("/") + "/")):
        return "~" + path[len(home.rstrip("/")):]
    return path


def keep_run(run: Path, root: Path, cpu: str | None = None) -> Path:
    """Copy a finished run's config.yaml, git.txt and eval.json into `root/<task>/<variant>/seed<k>/` and write
    training.json beside them (iterations, frames and hours of collection + update summed from metrics.jsonl,
    the date of its last row's file, the CPU: `cpu`, or this machine's). Never a checkpoint. The config's
    run_dir / runs_root become the results tree's path relative to the working directory (or to itself), so no
    machine path is kept. Returns the directory."""
    import datetime

    run = Path(run)
    try:
        ev = json.loads((run / "eval.json").read_text(encoding="utf-8"))
        task, variant, seed = str(ev["task"]), str(ev["variant"]), int(ev["seed"])
        cfg = yaml.safe_load((run / "config.yaml").read_text(encoding="utf-8"))
        commit = (run / "git.txt").read_text(encoding="utf-8")
        lines = (run / "metrics.jsonl").read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError, yaml.YAMLError) as exc:
        raise ConfigError(f"keep={run}: not a finished run directory (it needs eval.json, config.yaml, git.txt "
                          f"and metrics.jsonl): {' '.join(str(exc).split())}") from None
    rows = [json.loads(line) for line in lines if line.strip()]
    if not rows or not isinstance(cfg, dict):
        raise ConfigError(f"keep={run}: metrics.jsonl has no rows or config.yaml is not a mapping")
    dest = Path(root) / task / variant / f"seed{seed}"
    dest.mkdir(parents=True, exist_ok=True)
    try:  # the results tree as seen from here (docs/results), never an absolute path of this machine
        shown = Path(root).resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        shown = Path(".")
    cfg["run_dir"] = (shown / task / variant / f"seed{seed}").as_posix()
    cfg["runs_root"] = shown.as_posix()
    source = cfg.get("init_from_resolved") if isinstance(cfg.get("init_from_resolved"), dict) else {}
    if isinstance(source.get("path"), str) and Path(source["path"]).is_absolute():  # a warm start's source file:
        where = Path(source["path"])  # the repository's prior by its place in the repository, else its name only
        source["path"] = f"priors/{where.name}" if where.parent.name == "priors" else where.name
    home = str(Path.home())
    for entry in cfg.get("history") or []:  # where the run lived before (a move, a fork): home-relative, as "~/..."
        for key, values in (entry.get("changed") or {}).items():
            if key in ("run_dir", "runs_root", "fork_from"):
                entry["changed"][key] = [_home_relative(v, home) for v in values]
        if "forked_from" in entry:
            entry["forked_from"] = _home_relative(entry["forked_from"], home)
    if isinstance(cfg.get("fork_from"), str):
        cfg["fork_from"] = _home_relative(cfg["fork_from"], home)
    (dest / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False, allow_unicode=True), encoding="utf-8")
    (dest / "git.txt").write_text(commit, encoding="utf-8")
    (dest / "eval.json").write_text(json.dumps(ev, indent=1) + "\n", encoding="utf-8")
    seconds = sum(float(r.get("collect_s", 0.0)) + float(r.get("update_s", 0.0)) for r in rows)
    date = datetime.date.fromtimestamp((run / "metrics.jsonl").stat().st_mtime).isoformat()
    training = {"iterations": int(rows[-1]["iteration"]), "frames": int(rows[-1]["frames"]),
                "hours": round(seconds / 3600, 2), "date": date, "cpu": cpu or cpu_name()}
    (dest / TRAINING).write_text(json.dumps(training, indent=1) + "\n", encoding="utf-8")
    return dest


def aggregate(runs: pd.DataFrame, task: str, spec: dict[str, Any]) -> pd.DataFrame:
    """One row per variant of the table (paper order): seeds found, mean and std of each column's metric, and
    the best seed's values. Variants without runs get NaN."""
    columns = [c["metric"] for c in spec["columns"]]
    out = []
    mine = runs[runs["task"] == task] if len(runs) else runs
    for variant in spec["rows"]:
        group = mine[mine["variant"] == variant] if len(mine) else mine
        row: dict[str, Any] = {"variant": variant, "seeds": sorted(group["seed"].tolist()) if len(group) else []}
        best = None
        if spec.get("best_by") and len(group) and spec["best_by"] in group and group[spec["best_by"]].notna().any():
            best = group.loc[group[spec["best_by"]].idxmax()]
        row["best_seed"] = int(best["seed"]) if best is not None else None
        for metric in columns:
            values = group[metric] if len(group) and metric in group else pd.Series(dtype=float)
            row[f"{metric}_mean"] = float(values.mean()) if values.notna().any() else math.nan
            row[f"{metric}_std"] = float(values.std(ddof=1)) if values.notna().sum() > 1 else math.nan
            row[f"{metric}_best"] = float(best[metric]) if best is not None and metric in best else math.nan
            # documented values keep the decimals they were written with (0.035 is not printed as 0.0350)
            written = group[f"{metric}__decimals"] if len(group) and f"{metric}__decimals" in group else None
            row[f"{metric}_decimals"] = (int(written.max()) if written is not None and written.notna().all()
                                         and written.notna().any() else None)
        row["frames"] = [float(f) for f in group["frames"] if pd.notna(f)] if len(group) and "frames" in group else []
        row["hours"] = [float(h) for h in group["hours"] if pd.notna(h)] if len(group) and "hours" in group else []
        sources = set(group["source"]) if len(group) and "source" in group else set()
        row["source"] = ("documented only" if sources == {"documented"} else "runs + documented"
                         if "documented" in sources else "runs" if len(group) else "")
        out.append(row)
    return pd.DataFrame(out)


def _span(values: list[float], fmt) -> str:
    """One value, or the range the seeds span ('10.45', '2.46-10.45'); '-' for none."""
    if not values:
        return "-"
    lo, hi = fmt(min(values)), fmt(max(values))
    return lo if lo == hi else f"{lo}-{hi}"


def extra_columns(agg: pd.DataFrame) -> bool:
    """Whether a table shows frames, hours and where its rows come from: where any row has one of them."""
    return bool(len(agg)) and any(bool(r["frames"]) or bool(r["hours"]) or r["source"] == "documented only"
                                  or r["source"] == "runs + documented" for _, r in agg.iterrows())


def _num(x: float | None, digits: int) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def _pm(mean, std, digits: int, latex: bool = False) -> str:
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "-"
    sign = " $\\pm$ " if latex else " ± "
    return f"{_num(mean, digits)}{sign}{_num(std, digits)}"


def table_cells(task: str, spec: dict[str, Any], agg: pd.DataFrame, latex: bool = False) -> tuple[list[str], list[list[str]]]:
    """Header and rows of one table: per column, ours (mean ± std, best) and the paper's (mean ± std, best)."""
    header = ["Policy", "seeds"]
    for c in spec["columns"]:
        header += [f"{c['label']} ours", *(["ours best"] if c.get("best") else []),
                   "paper", *(["paper best"] if c.get("best") else [])]
    extra = extra_columns(agg)
    if extra:
        header += ["frames (M)", "hours", "data"]
    body = []
    for _, row in agg.iterrows():
        v = row["variant"]
        cells = [spec["rows"][v], str(len(row["seeds"]))]
        paper = (spec.get("paper") or {}).get(v) or {}
        for c in spec["columns"]:
            m, d = c["metric"], int(c["digits"])
            ours = d if row.get(f"{m}_decimals") is None or pd.isna(row.get(f"{m}_decimals")) \
                else min(d, int(row[f"{m}_decimals"]))
            shown = c.get("rows") is None or v in c["rows"]
            cells.append(_pm(row[f"{m}_mean"], row[f"{m}_std"], ours, latex) if shown else "-")
            if c.get("best"):
                cells.append(_num(row[f"{m}_best"], ours) if shown and pd.notna(row["best_seed"]) else "-")
            p = paper.get(m)
            cells.append(_pm(p[0], p[1], d, latex) if p else "-")
            if c.get("best"):
                cells.append(_num(p[2], d) if p and len(p) > 2 else "-")
        if extra:
            cells += [_span(row["frames"], lambda f: f"{f / 1e6:.2f}"), _span(row["hours"], lambda h: f"{h:.2f}"),
                      row["source"] or "-"]
        body.append(cells)
    return header, body


def seed_count(agg: pd.DataFrame) -> str:
    """How many seeds our rows hold, as counted: "2 seeds", "1-3 seeds per row", "no runs"."""
    counts = sorted({len(s) for s in agg["seeds"] if len(s)}) if len(agg) else []
    if not counts:
        return "no runs"
    if len(counts) == 1:
        return f"{counts[0]} seed{'s' if counts[0] != 1 else ''}"
    return f"{counts[0]}-{counts[-1]} seeds per row"


def render(task: str, spec: dict[str, Any], agg: pd.DataFrame, fmt: str) -> str:
    header, body = table_cells(task, spec, agg, latex=fmt == "latex")
    # the caption is the paper's (its seed count); ours is counted from the runs found
    title = f"ours: {seed_count(agg)}, mean ± std; paper: {spec['caption']}"
    if fmt == "csv":
        import csv
        import io

        buf = io.StringIO()
        writer = csv.writer(buf)
        writer.writerow(["task", *header])
        for cells in body:
            writer.writerow([task, *cells])
        return buf.getvalue().rstrip("\n")
    if fmt == "latex":
        lines = [f"% {title}", "\\begin{tabular}{l" + "c" * (len(header) - 1) + "}", "\\toprule",
                 " & ".join(h.replace("%", "\\%") for h in header) + " \\\\", "\\midrule"]
        lines += [" & ".join(c.replace("%", "\\%") for c in cells) + " \\\\" for cells in body]
        lines += ["\\bottomrule", "\\end{tabular}"]
        return "\n".join(lines)
    lines = [f"### {task} ({title})", "", "| " + " | ".join(header) + " |",
             "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cells) + " |" for cells in body]
    return "\n".join(lines)


def notes(task: str, spec: dict[str, Any], agg: pd.DataFrame, found: Scan, seeds: list[int]) -> list[str]:
    """What is missing for this table: seeds per variant, unfinished runs and unreadable files of the task."""
    out, empty = [], []
    for _, row in agg.iterrows():
        label = spec["rows"][row["variant"]]
        if not row["seeds"]:
            empty.append(f"{label} ({row['variant']})")
            continue
        missing = [s for s in seeds if s not in row["seeds"]]
        if missing:
            out.append(f"{label} ({row['variant']}): missing seeds {missing}")
        if pd.notna(row["best_seed"]):
            out.append(f"{label}: best seed {int(row['best_seed'])} (by {spec['best_by']})")
    if empty:
        out.append(f"no runs yet: {', '.join(empty)}")
    out += provenance(task, spec, found)
    for path in found.unfinished:
        if f"/{task}/" in f"/{path.as_posix()}/":
            out.append(f"unfinished run (no eval.json): {path}")
    for path, of_task, note in found.partial:
        if of_task == task:
            out.append(f"unfinished run, not counted (its eval.json {note}; train it again to finish): {path}")
    return out


def provenance(task: str, spec: dict[str, Any], found: Scan) -> list[str]:
    """Where each row's seeds come from: for a documented row its date, commit, CPU and page; for a run directory
    its path, commit (git.txt) and, where training.json has them, date and CPU."""
    runs = found.runs
    if not len(runs) or "source" not in runs:
        return []
    out = []
    mine = runs[(runs["task"] == task) & runs["variant"].isin(list(spec["rows"]))]
    order = {v: i for i, v in enumerate(spec["rows"])}
    for _, r in sorted(mine.iterrows(), key=lambda item: (order[item[1]["variant"]], item[1]["seed"])):
        label = f"{spec['rows'][r['variant']]} seed {r['seed']}"
        if r["source"] == "documented":
            out.append(f"{label}: documented only, {r['date']}, commit {r['commit']}, {r['cpu']} ({r['page']})")
        elif r["source"] == "run":
            where = [f"commit {r['commit']}" if pd.notna(r.get("commit")) and r.get("commit") else "commit unknown"]
            where += [str(r[k]) for k in ("date", "cpu") if pd.notna(r.get(k)) and r.get(k)]
            out.append(f"{label}: run {r['run']}, {', '.join(where)}")
    return out


def skipped_files(found: Scan, tables: dict[str, Any]) -> list[str]:
    """Every eval.json that no table uses, and why: unreadable, or of a task without a paper table."""
    out = [f"skipped {path}: {why}" for path, why in found.unreadable]
    if len(found.runs):
        for _, r in found.runs[~found.runs["task"].isin(list(tables))].iterrows():
            out.append(f"skipped {Path(r['run']) / 'eval.json'}: task {r['task']!r} has no paper table "
                       f"(tables: {', '.join(tables)})")
    return out


def build(root: Path, task: str | None = None, fmt: str = "md", seeds: list[int] | None = None) -> str:
    """Every requested table with at least one run (or the one `task` asked for), with its notes."""
    tables = paper_tables()
    if task is not None and task not in tables:
        raise ConfigError(f"no paper table for task {task!r}; tables: {', '.join(tables)}")
    found = scan(root)
    seeds = list(range(5)) if seeds is None else seeds
    present = set(found.runs["task"]) if len(found.runs) else set()
    pending = {t for t in tables for p in found.unfinished if f"/{t}/" in f"/{p.as_posix()}/"}
    pending |= {t for _, t, _ in found.partial}
    chosen = [task] if task else [t for t in tables if t in present or t in pending]
    parts = []
    for t in chosen:
        spec = tables[t]
        agg = aggregate(found.runs, t, spec)
        text = render(t, spec, agg, fmt)
        extra = notes(t, spec, agg, found, seeds)
        if extra and fmt != "csv":
            prefix = "% " if fmt == "latex" else "- "
            text += "\n\n" + "\n".join(prefix + line for line in extra)
        parts.append(text)
    skipped = skipped_files(found, tables)
    if fmt == "csv":  # the csv stays machine-readable: what was skipped (and not counted) goes to stderr
        for line in skipped + [f"unfinished run, not counted (its eval.json {note}): {path}"
                               for path, _, note in found.partial]:
            cli.echo(line, sys.stderr)
        skipped = []
    prefix = "% " if fmt == "latex" else "- "
    tail = ("\n\n" + "\n".join(prefix + line for line in skipped)) if skipped else ""
    if not parts:
        return f"no evaluated runs under {root}" + tail
    footer = "" if fmt == "csv" else ("\n\n" + ("% " if fmt == "latex" else "")
                                       + "± is the sample standard deviation over seeds (ddof = 1)")
    return "\n\n".join(parts) + tail + footer


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    args = cli.parse(
        argv, "python -m blinddex.tables", __doc__,
        cli.Key("root", type=Path, positional=True, required=True,
                help="runs root or results tree (searched recursively for eval.json; documented.yaml read)"),
        cli.Key("task", None, "one table only: locomotion, football, skateboard, suitcase (default: every task "
                "with a run)"),
        cli.Key("format", "md", "output format", choices=("md", "csv", "latex")),
        cli.Key("seeds", "0-4", "the seeds each row should have (as the paper)"),
        cli.Key("keep", None, "first copy this finished run's config.yaml, git.txt, eval.json and a training.json "
                "into ROOT/<task>/<variant>/seed<k>/", type=Path, metavar="RUN"),
        cli.Key("cpu", None, "with keep: the CPU that trained the run (default: this machine's)"),
    )
    seeds = cli.parse_int_list(args.seeds, "seeds")
    if args.keep is not None:
        if args.root.exists() and not args.root.is_dir():
            raise ConfigError(f"runs root {args.root} is not a directory")
        if not (args.keep / "eval.json").is_file():
            raise ConfigError(f"keep={args.keep}: no eval.json there (keep copies a finished run)")
        args.root.mkdir(parents=True, exist_ok=True)
        cli.echo(f"kept {keep_run(args.keep, args.root, args.cpu)}", sys.stderr)
    if not args.root.is_dir():
        raise ConfigError(f"runs root {args.root} is not a directory")
    cli.echo(build(args.root, args.task, args.format, seeds), sys.stdout)



if __name__ == "__main__":
    main()
