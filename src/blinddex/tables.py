"""The paper's tables from evaluated runs: mean ± std over seeds, the best seed, the paper's values beside.

    python -m blinddex.tables runs                       # every table with at least one run, as Markdown
    python -m blinddex.tables runs --task football --format latex
    python -m blinddex.tables runs --format csv --seeds 0-4

Every `eval.json` under ROOT is one run (its task, variant and seed are read from it). Runs are grouped by
(task, variant) and shown in the paper's row order. "± std" is the sample standard deviation over seeds
(ddof = 1; shown as ± n/a for a single seed). The best seed is the one with the highest `best_by` metric
(success; ties go to the lowest seed), and every "best" column is that seed's value, as in the paper. The paper's published values
(`paper_tables.yaml`) are printed beside ours. Missing seeds (of `--seeds`), unfinished runs (a run directory
without eval.json) are listed under the table; every eval.json no table uses (unreadable, or of a task
without a paper table) is listed at the end, with the reason.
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

from blinddex.config import ArgumentParser, key_value_args, parse_int_list
from blinddex.errors import ConfigError, exit_on_user_error

PAPER_TABLES = Path(__file__).with_name("paper_tables.yaml")


def paper_tables() -> dict[str, Any]:
    """The paper's tables as data (see paper_tables.yaml)."""
    return yaml.safe_load(PAPER_TABLES.read_text())


@dataclass
class Scan:
    """What a runs root holds: one row per evaluated run, and what could not be used."""

    runs: pd.DataFrame
    unfinished: list[Path] = field(default_factory=list)
    unreadable: list[tuple[Path, str]] = field(default_factory=list)


def is_backup(path: Path) -> bool:
    """A run moved aside by force=true (<dir>.old-<time>), or anything inside one: not a current run."""
    return any(".old-" in part for part in Path(path).parts)


def scan(root: Path) -> Scan:
    """Find every run under `root`: eval.json files (read), and run directories without one (unfinished).
    Runs moved aside by force=true (`<dir>.old-<time>`) are left out."""
    root = Path(root)
    rows, unreadable = [], []
    for path in sorted(p for p in root.rglob("eval.json") if not is_backup(p.relative_to(root))):
        try:
            ev = json.loads(path.read_text())
            if not isinstance(ev, dict) or not isinstance(ev.get("metrics"), dict):
                raise ValueError("not an eval.json: it needs a 'metrics' mapping")
            row = {"task": str(ev["task"]), "variant": str(ev["variant"]), "seed": int(ev["seed"]),
                   "episodes": int(ev["episodes"]), "run": str(path.parent)}
            row.update({k: (math.nan if v is None else float(v)) for k, v in ev["metrics"].items()})
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
            unreadable.append((path, " ".join(f"{type(exc).__name__}: {exc}".split())))
            continue
        rows.append(row)
    finished = {Path(r["run"]) for r in rows} | {p.parent for p, _ in unreadable}
    unfinished = sorted(p.parent for p in root.rglob("config.yaml")
                        if p.parent not in finished and (p.parent / "metrics.jsonl").exists()
                        and not is_backup(p.relative_to(root)))
    return Scan(pd.DataFrame(rows), unfinished, unreadable)


def parse_seeds(text: str) -> list[int]:
    """'0-4' -> [0, 1, 2, 3, 4]; '0,2,5' -> [0, 2, 5]; ranges and values may be mixed ('0-2,7')."""
    return parse_int_list(text, "seeds")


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
        out.append(row)
    return pd.DataFrame(out)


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
    body = []
    for _, row in agg.iterrows():
        v = row["variant"]
        cells = [spec["rows"][v], str(len(row["seeds"]))]
        paper = (spec.get("paper") or {}).get(v) or {}
        for c in spec["columns"]:
            m, d = c["metric"], int(c["digits"])
            shown = c.get("rows") is None or v in c["rows"]
            cells.append(_pm(row[f"{m}_mean"], row[f"{m}_std"], d, latex) if shown else "-")
            if c.get("best"):
                cells.append(_num(row[f"{m}_best"], d) if shown and pd.notna(row["best_seed"]) else "-")
            p = paper.get(m)
            cells.append(_pm(p[0], p[1], d, latex) if p else "-")
            if c.get("best"):
                cells.append(_num(p[2], d) if p and len(p) > 2 else "-")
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
    out = []
    for _, row in agg.iterrows():
        missing = [s for s in seeds if s not in row["seeds"]]
        if missing:
            out.append(f"{spec['rows'][row['variant']]} ({row['variant']}): missing seeds {missing}")
        if pd.notna(row["best_seed"]):
            out.append(f"{spec['rows'][row['variant']]}: best seed {int(row['best_seed'])} (by {spec['best_by']})")
    for path in found.unfinished:
        if f"/{task}/" in f"/{path.as_posix()}/":
            out.append(f"unfinished run (no eval.json): {path}")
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
    if fmt == "csv":  # the csv stays machine-readable: what was skipped goes to stderr
        for line in skipped:
            print(line, file=sys.stderr)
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
    parser = ArgumentParser(prog="python -m blinddex.tables", description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path, help="runs root (searched recursively for eval.json)")
    parser.add_argument("--task", default=None, help="one table only (locomotion, football, skateboard, suitcase)")
    parser.add_argument("--format", choices=("md", "csv", "latex"), default="md")
    parser.add_argument("--seeds", default="0-4", help="the seeds each row should have (default 0-4, as the paper)")
    args = parser.parse_args(key_value_args(argv, ('root',)))
    if not args.root.is_dir():
        raise ConfigError(f"runs root {args.root} is not a directory")
    print(build(args.root, args.task, args.format, parse_seeds(args.seeds)))


if __name__ == "__main__":
    main()
