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

import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

import yaml

from blinddex.config import ArgumentParser, parse_int_list
from blinddex.errors import ConfigError, exit_on_user_error


def load_sweep(path: Path) -> dict[str, Any]:
    """A sweep file, checked: a known task (a paper table), seeds as integers and ranges, stages that each
    list known variants, overrides as a list of strings. Every problem is one error naming the file."""
    from blinddex.config import group_options
    from blinddex.tables import paper_tables

    try:
        spec = yaml.safe_load(Path(path).read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ConfigError(f"sweep file {path} is unreadable: {' '.join(str(exc).split())[:200]}") from None

    def bad(what: str) -> ConfigError:
        return ConfigError(f"sweep file {path}: {what}")

    if not isinstance(spec, dict) or not all(k in spec for k in ("task", "seeds", "stages")):
        raise bad("it needs task, seeds and stages (see sweeps/*.yaml)")
    tasks = sorted(paper_tables())
    if spec["task"] not in tasks:
        raise bad(f"unknown task {spec['task']!r}; tasks: {', '.join(tasks)}")
    try:
        spec["seeds"] = ",".join(str(s) for s in parse_int_list(str(spec["seeds"]).replace(" ", ""), "seeds"))
    except ConfigError as exc:
        raise bad(str(exc)) from None
    stages = spec["stages"]
    if not isinstance(stages, list) or not stages:
        raise bad("stages must be a non-empty list of {variants: [...]}")
    known = group_options("variant")
    for i, stage in enumerate(stages, start=1):
        variants = stage.get("variants") if isinstance(stage, dict) else None
        if not isinstance(variants, list) or not variants or not all(isinstance(v, str) for v in variants):
            raise bad(f"stage {i} needs variants: a non-empty list of variant names")
        unknown = [v for v in variants if v not in known]
        if unknown:
            raise bad(f"stage {i}: unknown variant {unknown[0]!r}; variants: {', '.join(known)}")
    overrides = spec.setdefault("overrides", [])
    if not isinstance(overrides, list) or not all(isinstance(o, str) for o in overrides):
        raise bad("overrides must be a list of key=value strings")
    return spec


def stage_commands(spec: dict[str, Any], extra: list[str]) -> list[list[str]]:
    """The train command of each stage."""
    return [[sys.executable, "-m", "blinddex.train", "-m", f"task={spec['task']}",
             f"variant={','.join(stage['variants'])}", f"seed={spec['seeds']}", *spec["overrides"], *extra]
            for stage in spec["stages"]]


def jobs(spec: dict[str, Any]) -> list[tuple[int, str, str, int]]:
    """(stage, task, variant, seed) of every job."""
    seeds = parse_int_list(spec["seeds"], "seeds")
    return [(i + 1, spec["task"], v, s) for i, stage in enumerate(spec["stages"]) for v in stage["variants"]
            for s in seeds]


def implemented(task: str) -> bool:
    from blinddex.envs.registry import get_task

    try:
        get_task(task)
    except ConfigError:
        return False
    return True


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    parser = ArgumentParser(prog="python -m blinddex.sweep", description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path, help="a sweep file (sweeps/*.yaml)")
    parser.add_argument("--dry-run", action="store_true", help="print the commands and jobs, run nothing")
    parser.add_argument("overrides", nargs="*", help="train overrides for every job (runs_root=..., "
                                                     "hydra/launcher=slurm, scale=smoke, ...)")
    args = parser.parse_args(argv)
    spec = load_sweep(args.sweep)
    all_jobs = jobs(spec)
    commands = stage_commands(spec, args.overrides)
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
