"""Launch one paper table's grid (task x variants x seeds) from a sweep file, stage by stage.

    python -m blinddex.sweep sweeps/football.yaml --dry-run            # the jobs and what waits for what
    python -m blinddex.sweep sweeps/football.yaml                      # locally, one Hydra multirun per stage
    python -m blinddex.sweep sweeps/football.yaml hydra/launcher=slurm # Slurm: every stage at once, then exit
    python -m blinddex.sweep sweeps/football.yaml seeds=0-1 variants=privileged,distilled scale=smoke

A sweep file (sweeps/*.yaml) names the task, the seeds (`0-4`), the stages (each a list of variants) and the
overrides every job gets. `seeds=` and `variants=` narrow the file's grid from the command line; every other
key=value is a train override for every job; flags and overrides go in any order (`--dry-run` or
`dry_run=true`, `--help` lists the keys). Each stage is one
`python -m blinddex.train -m ...` command. Locally the next stage starts when the previous one has finished,
which is how distilled students find their finished privileged teachers. On Slurm
(`hydra/launcher=slurm`) every stage is submitted at once: a student's job depends on its own teacher's job
(`--dependency=afterok`), the job ids are printed and the sweep exits (`--wait` waits for every job). Jobs that
finished before are skipped by train itself, and unfinished ones resume, so a sweep can simply be launched
again. A task that is not implemented yet is reported and skipped.
"""

from __future__ import annotations

import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

import yaml

from blinddex import cli
from blinddex.cli import parse_int_list
from blinddex.errors import ConfigError, exit_on_user_error


def load_sweep(path: Path) -> dict[str, Any]:
    """A sweep file, checked: a known task (a paper table), seeds as integers and ranges, stages that each
    list known variants, overrides as a list of strings. Every problem is one error naming the file."""
    from blinddex.config import group_options
    from blinddex.tables import paper_tables

    try:
        spec = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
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


def narrow(spec: dict[str, Any], seeds: str | None, variants: str | None, path: Path) -> dict[str, Any]:
    """The sweep restricted to the given seeds (a subset, "0-1,3") and variants (a subset of the stages')."""
    if seeds is not None:
        wanted = parse_int_list(seeds.replace(" ", ""), "seeds")
        known = parse_int_list(spec["seeds"], "seeds")
        extra = [s for s in wanted if s not in known]
        if extra:
            raise ConfigError(f"seeds={seeds}: seed(s) {extra} are not in {path}'s seeds {spec['seeds']}")
        spec = {**spec, "seeds": ",".join(map(str, wanted))}
    if variants is not None:
        wanted_v = [v for v in variants.split(",") if v]
        known_v = [v for stage in spec["stages"] for v in stage["variants"]]
        unknown = [v for v in wanted_v if v not in known_v]
        if unknown or not wanted_v:
            raise ConfigError(f"variants={variants}: {unknown[0] if unknown else 'nothing'} is not a variant of "
                              f"{path} (its variants: {', '.join(known_v)})")
        stages = [{**st, "variants": [v for v in st["variants"] if v in wanted_v]} for st in spec["stages"]]
        spec = {**spec, "stages": [st for st in stages if st["variants"]]}
    return spec


def is_slurm(overrides: list[str]) -> bool:
    return any(o.split("=", 1)[0] == "hydra/launcher" and o.split("=", 1)[1] == "slurm" for o in overrides)


def stage_commands(spec: dict[str, Any], extra: list[str], wait: bool = True) -> list[list[str]]:
    """The train command of each stage (on Slurm without `wait`: submit and return)."""
    tail = ["hydra.launcher.wait=false"] if is_slurm(extra) and not wait else []
    return [[sys.executable, "-m", "blinddex.train", "-m", f"task={spec['task']}",
             f"variant={','.join(stage['variants'])}", f"seed={spec['seeds']}", *spec["overrides"], *extra, *tail]
            for stage in spec["stages"]]


def teacher_of(variant: str) -> str | None:
    """The variant a distilled variant's students learn from (None for every other variant)."""
    from blinddex.config import CONF_DIR

    try:
        cfg = yaml.safe_load((CONF_DIR / "variant" / f"{variant}.yaml").read_text(encoding="utf-8")) or {}
    except OSError:
        return None
    return cfg.get("teacher_variant") if cfg.get("learner") == "dagger" else None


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
    parser = cli.parser_of(
        "python -m blinddex.sweep", __doc__,
        cli.Key("sweep", type=Path, positional=True, required=True, help="a sweep file (sweeps/*.yaml)"),
        cli.Key("seeds", None, "a subset of the file's seeds, e.g. 0-1,3 (default: all of them)"),
        cli.Key("variants", None, "a subset of the file's variants, e.g. privileged,distilled (default: all of them)"),
        cli.Key("dry_run", False, "print the commands, the jobs and what waits for what; run nothing", switch=True),
        cli.Key("wait", False, "on Slurm, wait for every job (default: false, submit every stage with "
                               "dependencies and exit)", switch=True),
        cli.Key("overrides", positional=True, nargs="*", metavar="KEY=VALUE",
                help="every other key=value is a train override for every job (runs_root=..., "
                     "hydra/launcher=slurm, scale=smoke, ...)"),
        passthrough="overrides")
    args = parser.parse(argv)
    bare = [o for o in args.overrides if "=" not in o]
    if bare:
        parser.error(f"{bare[0]!r} is neither a key nor a train override key=value")
    overrides = args.overrides
    spec = narrow(load_sweep(args.sweep), args.seeds, args.variants, args.sweep)
    if implemented(spec["task"]):  # every stage's variant is one the task supports, --dry-run or not
        from blinddex.envs.registry import check_task_variant

        for variant in dict.fromkeys(v for stage in spec["stages"] for v in stage["variants"]):
            try:
                check_task_variant(spec["task"], variant)
            except ConfigError as exc:
                raise ConfigError(f"sweep file {args.sweep}: {exc}") from None
    all_jobs = jobs(spec)
    slurm = is_slurm(overrides)
    commands = stage_commands(spec, overrides, wait=args.wait)
    print(f"{args.sweep}: task {spec['task']}, {len(all_jobs)} jobs in {len(commands)} stage(s)"
          + (" on Slurm: " + ("waiting for every job" if args.wait else "every stage submitted at once, "
                              "students after their teachers' jobs") if slurm else ""))
    if not implemented(spec["task"]):
        print(f"task {spec['task']!r} is not implemented yet: nothing to launch")
        return
    for i, cmd in enumerate(commands, start=1):
        stage_jobs = [j for j in all_jobs if j[0] == i]
        print(f"stage {i} ({len(stage_jobs)} jobs): {shlex.join(cmd[1:])}")
        if args.dry_run:
            for _, task, variant, seed in stage_jobs:
                teacher = teacher_of(variant)
                after = (f"   after {task}/{teacher}/seed{seed} ({'its job' if slurm else 'stage ' + str(i - 1)})"
                         if teacher else "")
                print(f"  {task}/{variant}/seed{seed}{after}")
            continue
        proc = subprocess.run(cmd)
        if proc.returncode != 0:
            print(f"error: stage {i} failed (exit status {proc.returncode}); later stages not started",
                  file=sys.stderr)
            sys.exit(proc.returncode)
    if slurm and not args.dry_run and not args.wait:
        print("all stages submitted; follow them with squeue / sacct, then python -m blinddex.tables <runs_root>")


if __name__ == "__main__":
    main()
