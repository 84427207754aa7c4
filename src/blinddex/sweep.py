"""Launch one paper table's grid (task x variants x seeds) from a sweep file, stage by stage.

    python -m blinddex.sweep sweeps/football.yaml --dry-run            # the jobs, without running them
    python -m blinddex.sweep sweeps/football.yaml                      # locally, one Hydra multirun per stage
    python -m blinddex.sweep sweeps/football.yaml hydra/launcher=slurm hydra.launcher.partition=gpu
    python -m blinddex.sweep sweeps/football.yaml scale=smoke runs_root=/tmp/runs   # any train override

A sweep file (sweeps/*.yaml) names the task, the seeds (`0-4`), the stages (each a list of variants) and the
overrides every job gets. Each stage is one `python -m blinddex.train -m ...` command; the next stage starts
when it has finished (Hydra's launchers, submitit's included, wait for their jobs), which is how distilled
students find their finished privileged teachers. Jobs that finished before are skipped by train itself, and
unfinished ones resume, so a sweep can simply be launched again. A task that is not implemented yet is
reported and skipped.
"""

from __future__ import annotations

import argparse
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

import yaml

from blinddex.config import expand_ranges
from blinddex.errors import BlindDexError, ConfigError


def load_sweep(path: Path) -> dict[str, Any]:
    try:
        spec = yaml.safe_load(Path(path).read_text())
        for key in ("task", "seeds", "stages"):
            spec[key]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise ConfigError(f"sweep file {path} is unreadable or incomplete (task, seeds, stages): {exc}") from None
    return spec


def stage_commands(spec: dict[str, Any], extra: list[str]) -> list[list[str]]:
    """The train command of each stage."""
    seeds = expand_ranges([f"seed={spec['seeds']}"])[0]
    return [[sys.executable, "-m", "blinddex.train", "-m", f"task={spec['task']}",
             f"variant={','.join(stage['variants'])}", seeds, *spec.get("overrides", []), *extra]
            for stage in spec["stages"]]


def jobs(spec: dict[str, Any]) -> list[tuple[int, str, str, int]]:
    """(stage, task, variant, seed) of every job."""
    seeds = [int(s) for s in expand_ranges([f"seed={spec['seeds']}"])[0].split("=", 1)[1].split(",")]
    return [(i + 1, spec["task"], v, s) for i, stage in enumerate(spec["stages"]) for v in stage["variants"]
            for s in seeds]


def implemented(task: str) -> bool:
    from blinddex.envs.registry import get_task

    try:
        get_task(task)
    except ConfigError:
        return False
    return True


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m blinddex.sweep", description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path, help="a sweep file (sweeps/*.yaml)")
    parser.add_argument("--dry-run", action="store_true", help="print the commands and jobs, run nothing")
    parser.add_argument("overrides", nargs="*", help="train overrides for every job (runs_root=..., "
                                                     "hydra/launcher=slurm, scale=smoke, ...)")
    args = parser.parse_args(argv)
    try:
        spec = load_sweep(args.sweep)
        all_jobs = jobs(spec)
        commands = stage_commands(spec, args.overrides)
    except BlindDexError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    print(f"{args.sweep}: task {spec['task']}, {len(all_jobs)} jobs in {len(commands)} stage(s)")
    if not implemented(spec["task"]):
        print(f"task {spec['task']!r} is not implemented yet: nothing to launch")
        return
    for i, cmd in enumerate(commands, start=1):
        stage_jobs = [j for j in all_jobs if j[0] == i]
        print(f"stage {i} ({len(stage_jobs)} jobs): {shlex.join(cmd[1:])}")
        if args.dry_run:
            for _, task, variant, seed in stage_jobs:
                print(f"  {task}/{variant}/seed{seed}")
            continue
        proc = subprocess.run(cmd)
        if proc.returncode != 0:
            print(f"error: stage {i} failed (exit status {proc.returncode}); later stages not started",
                  file=sys.stderr)
            sys.exit(proc.returncode)


if __name__ == "__main__":
    main()
