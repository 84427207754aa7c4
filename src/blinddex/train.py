"""Train a policy (and evaluate it at the end): the Hydra entry point of `blinddex.runner.Runner`.

    python -m blinddex.train task=TASK variant=VARIANT seed=0           # paper scale
    python -m blinddex.train task=TASK variant=VARIANT scale=quick      # CPU-sized (the README's main job)
    python -m blinddex.train -m task=TASK variant=V1,V2 seed=0-4        # a grid (Hydra multirun)
    python -m blinddex.train --help                                     # every option and group (the tasks)

The run directory (`run_dir`, default runs/<task>/<variant>/seed<seed>; or Hydra's `hydra.run.dir`, and in a
multirun `hydra.sweep.dir`/<task>/<variant>/seed<seed>) holds config.yaml, git.txt, metrics.jsonl, train.log,
checkpoint.pt, wandb/ and, after the final evaluation, eval.json.
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from blinddex.config import CONF_DIR, prepare_argv, validated
from blinddex.config.schema import check_devices_present
from blinddex.errors import ConfigError, exit_on_user_error
from blinddex.runner import Preempted, Runner


def resolve_output_dirs(cfg: dict[str, Any]) -> dict[str, Any]:
    """Where Hydra put this job is where the run lives: `hydra.run.dir` (default `${run_dir}`) for one run; in a
    multirun `hydra.sweep.dir` (default `${runs_root}`) is the root of the grid and the job's subdir its run."""
    if not HydraConfig.initialized():
        return cfg
    hc = HydraConfig.get()
    out = Path(hc.runtime.output_dir)
    if hc.mode == RunMode.MULTIRUN:
        if any(o.split("=", 1)[0].lstrip("+") == "run_dir" for o in hc.overrides.task):
            raise ConfigError("run_dir names one run; in a multirun choose the grid's root with runs_root=<dir> "
                              "(or hydra.sweep.dir=<dir>)")
        if Path(cfg["runs_root"]).resolve() != Path(hc.sweep.dir).resolve():
            cfg["runs_root"] = str(hc.sweep.dir)
    if Path(cfg["run_dir"]).resolve() != out.resolve():
        cfg["run_dir"] = str(out)
    return cfg


# the exit status of a run stopped by Ctrl-C, as a shell reports a process ended by SIGINT
INTERRUPTED_STATUS = 128 + signal.SIGINT


def exit_interrupted(exc: BaseException) -> None:
    """Ctrl-C: one line on stderr (what was kept, see `runner.Interrupted`) and exit status 130."""
    print(f"interrupted: {exc}" if str(exc) else "interrupted (Ctrl-C): stopped before the run started; nothing "
          "was written", file=sys.stderr, flush=True)
    sys.exit(INTERRUPTED_STATUS)


@exit_on_user_error
def _main(cfg: DictConfig) -> None:
    try:
        plain: dict[str, Any] = validated(OmegaConf.to_container(cfg, resolve=True))  # type: ignore[arg-type]
        check_devices_present(plain)  # where the job runs (a Slurm node), before its run directory is written
        Runner(resolve_output_dirs(plain)).run()
    except Preempted as exc:  # a preemption signal or the first Ctrl-C: checkpointed, the line logged
        if callable(exc.previous):  # e.g. submitit's handler: requeue this job
            exc.previous(exc.signum, None)
        sys.exit(128 + exc.signum)
    except KeyboardInterrupt as exc:
        exit_interrupted(exc)


@exit_on_user_error
def main() -> None:
    try:
        sys.argv[1:] = prepare_argv(sys.argv[1:], "train")
        hydra.main(config_path=str(CONF_DIR), config_name="train", version_base="1.3")(_main)()
    except KeyboardInterrupt as exc:  # while Hydra composes, before a run exists
        exit_interrupted(exc)


if __name__ == "__main__":
    main()
