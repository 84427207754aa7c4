"""The walking prior: one trained G1 walking policy that object-task runs warm-start from (`init_from=prior`).

    python -m blinddex.priors make run=<walking run dir> [evaluation=<eval.json>] [command="python -m ..."]
    python -m blinddex.priors make --help

`make` writes `priors/g1_walking.pt` (the run's actor and critic with their normalizers, and the layouts of their
inputs; no optimizer state; at most 8 MB) and `priors/g1_walking.yaml` beside it: the command, the commit and the
evaluation that produced it (the run's eval.json unless `evaluation=` names another), the iteration, the frames and
the file's sha256. The prior is replaced only when the walking observation layout changes (a run whose layout
cannot be mapped is refused by `init_from=prior` in one line). `blinddex.algos.warmstart` reads it.
"""

from __future__ import annotations

import hashlib
import io
import json
import sys
from pathlib import Path
from typing import Any, Mapping

from blinddex.errors import ConfigError, exit_on_user_error

PRIOR_FORMAT = "blinddex-prior-1"
PRIORS_DIR = Path(__file__).resolve().parents[2] / "priors"
PRIOR_FILE = "g1_walking.pt"
MAX_BYTES = 8 * 1024 * 1024  # a committed prior stays small (the limit)


def prior_path(must_exist: bool = False, root: Path | None = None) -> Path:
    """priors/g1_walking.pt; with `must_exist`, its absence is the one-line error saying how to make it."""
    path = (root or PRIORS_DIR) / PRIOR_FILE
    if must_exist and not path.is_file():
        raise ConfigError(f"init_from=prior: {path.parent.name}/{path.name} is not there; train a walking run "
                          f"(python -m blinddex.train task=locomotion variant=imu_pe ...) and make the prior from it: "
                          f"python -m blinddex.priors make run=<walking run dir>")
    return path


def source_of(state: Mapping[str, Any], path: Path):
    """The warm-start Source of a loaded prior file."""
    from blinddex.algos.warmstart import Source

    if state.get("format") != PRIOR_FORMAT:
        raise ConfigError(f"init_from={path} has format {state.get('format')}, this blinddex reads {PRIOR_FORMAT}; "
                          f"make the prior again (python -m blinddex.priors make run=<walking run dir>)")
    try:
        return Source(str(path), state["task"], state["variant"], int(state["iteration"]), int(state["frames"]),
                      dict(state["dims"]), dict(state["layouts"]), dict(state["states"]),
                      float(state["normalizer_eps"]), state.get("commit"))
    except KeyError as exc:
        raise ConfigError(f"init_from={path}: the prior is incomplete (no {exc})") from None


def prior_record(run_dir: Path) -> dict[str, Any]:
    """What a prior file holds, read from a run directory: its checkpoint's actor and critic (normalizers
    included, no optimizer state), their input layouts, and where they came from."""
    from blinddex.algos.warmstart import load_source

    run_dir = Path(run_dir)
    ckpt = run_dir / "checkpoint.pt"
    if not ckpt.is_file():
        raise ConfigError(f"run={run_dir} has no checkpoint.pt (a walking run directory that finished training)")
    src = load_source(ckpt)
    if src.normalizer_eps is None:
        raise ConfigError(f"run={run_dir} has no config.yaml beside its checkpoint")
    missing = [p for p in ("actor", "critic") if p not in src.states or src.layouts.get(p) is None]
    if missing:
        raise ConfigError(f"run={run_dir}: its checkpoint holds no {' or '.join(missing)} with its input layout "
                          f"(a PPO run is needed)")
    return {"format": PRIOR_FORMAT, "task": src.task, "variant": src.variant, "iteration": src.iteration,
            "frames": src.frames, "dims": src.dims, "layouts": {p: src.layouts[p] for p in ("actor", "critic")},
            "states": {p: {k: v.clone() for k, v in src.states[p].items()} for p in ("actor", "critic")},
            "normalizer_eps": src.normalizer_eps, "commit": src.commit}


def command_of(cfg: Mapping[str, Any]) -> str:
    """The training command, as far as config.yaml tells it (task, variant, seed, envs, iterations)."""
    return (f"python -m blinddex.train task={cfg['task']['name']} variant={cfg['variant']['name']} "
            f"seed={cfg['seed']} env.num_envs={cfg['env']['num_envs']} train.iterations={cfg['train']['iterations']}")


def make_prior(run_dir: Path, evaluation: Path | None = None, command: str | None = None,
               out_dir: Path | None = None) -> tuple[Path, Path]:
    """Write <out_dir>/g1_walking.pt and g1_walking.yaml (out_dir: priors/) from a walking run; returns both."""
    import torch
    import yaml

    from blinddex.runs import atomic_write_bytes, read_run_config

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError(f"run={run_dir}: no such run directory")
    cfg = read_run_config(run_dir)
    record = prior_record(run_dir)
    if record["task"] != "locomotion":
        raise ConfigError(f"run={run_dir} trained {record['task']}/{record['variant']}: the walking prior comes from "
                          f"a locomotion run")
    eval_path = Path(evaluation) if evaluation is not None else run_dir / "eval.json"
    if evaluation is not None and not eval_path.is_file():
        raise ConfigError(f"evaluation={evaluation}: no such file")
    ev = None
    if eval_path.is_file():
        try:
            ev = json.loads(eval_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ConfigError(f"evaluation={eval_path} is not readable JSON ({exc})") from None
        if (ev.get("task"), ev.get("variant")) != (record["task"], record["variant"]):
            raise ConfigError(f"evaluation={eval_path} evaluated {ev.get('task')}/{ev.get('variant')}, not the run's "
                              f"{record['task']}/{record['variant']}")
    buf = io.BytesIO()
    torch.save(record, buf)
    data = buf.getvalue()
    if len(data) > MAX_BYTES:
        raise ConfigError(f"the prior would be {len(data) / 2**20:.1f} MB, over the {MAX_BYTES // 2**20} MB a "
                          f"committed prior may take (smaller networks: algo.actor_hidden / algo.critic_hidden)")
    out_dir = Path(out_dir) if out_dir is not None else PRIORS_DIR
    out_dir.mkdir(parents=True, exist_ok=True)
    pt = prior_path(root=out_dir)
    meta = {
        "file": pt.name,
        "sha256": hashlib.sha256(data).hexdigest(),
        "bytes": len(data),
        "task": record["task"], "variant": record["variant"], "robot": cfg["robot"]["name"],
        "command": command or command_of(cfg) + "  # reconstructed from the run's config.yaml",
        "commit": record["commit"],
        "iteration": record["iteration"], "frames": record["frames"],
        "layouts": {p: {k: list(v) for k, v in record["layouts"][p].items()} for p in ("actor", "critic")},
        "hidden": {"actor": list(cfg["algo"]["actor_hidden"]), "critic": list(cfg["algo"]["critic_hidden"])},
        "evaluation": None if ev is None else {
            "episodes": ev.get("episodes"), "seed": ev.get("eval_seed"), "iteration": ev.get("iteration"),
            "metrics": ev.get("metrics"), "ended_by_pct": ev.get("ended_by_pct")},
    }
    header = ("# The walking prior that object-task runs warm-start from (init_from=prior): what produced\n"
              f"# {pt.name}. Written by python -m blinddex.priors make; replace both files together.\n")
    atomic_write_bytes(pt, data)
    yml = pt.with_suffix(".yaml")
    atomic_write_bytes(yml, (header + yaml.safe_dump(meta, sort_keys=False)).encode())
    return pt, yml


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    from blinddex import cli

    args = cli.parse(argv, "python -m blinddex.priors", __doc__,
                     cli.Key("action", help="what to do: make (write the walking prior from a run)",
                             positional=True, required=True, choices=("make",), metavar="make"),
                     cli.Key("run", type=Path, required=True, help="the walking run directory", metavar="DIR"),
                     cli.Key("evaluation", type=Path, help="its evaluation (default: <run>/eval.json)",
                             metavar="FILE"),
                     cli.Key("command", help="the command that trained the run (default: reconstructed from its "
                                             "config.yaml)", metavar="TEXT"),
                     cli.Key("out", type=Path, help="output directory (default: the checkout's priors/)",
                             metavar="DIR"))
    pt, yml = make_prior(args.run, args.evaluation, args.command, args.out)
    print(f"prior: {pt} ({pt.stat().st_size / 2**20:.2f} MB)\ndescription: {yml}")
    if not (args.evaluation or (Path(args.run) / "eval.json").is_file()):
        print("warning: the run has no eval.json; the prior's yaml names no evaluation", file=sys.stderr)


if __name__ == "__main__":
    main()
