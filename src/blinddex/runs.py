"""Run directories: resolved config, git commit, metrics log, atomic writes, console progress."""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Mapping

import yaml

from blinddex.errors import BlindDexError

log = logging.getLogger(__name__)


def git_commit() -> str:
    """The commit of the blinddex source tree, with '-dirty' if it has uncommitted changes, or 'unknown'."""
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10)
        if commit.returncode != 0:
            return "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=10)
        return commit.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temporary file next to `path`, then rename: readers never see a partial file."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2) + "\n").encode())


# config keys that may differ when an unfinished run is started again (they do not change what is trained)
RESUME_MAY_DIFFER = ("force", "teacher", "env.nthread", "train.torch_threads", "train.checkpoint_every",
                     "train.iterations", "eval.", "logger.")


def _flat(d: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(d, dict):
        return {prefix.rstrip("."): d}
    out: dict[str, Any] = {}
    for k, v in d.items():
        out.update(_flat(v, f"{prefix}{k}."))
    return out


def config_differences(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Keys whose values differ between two resolved configs, ignoring `RESUME_MAY_DIFFER`."""
    a, b = _flat(old), _flat(new)
    keys = sorted(set(a) | set(b))
    return [k for k in keys if a.get(k) != b.get(k) and not any(k == p or k.startswith(p) for p in RESUME_MAY_DIFFER)]


def prepare_run_dir(run_dir: Path, force: bool, cfg: dict[str, Any] | None = None) -> str:
    """What to do with `run_dir`: "new" (start), "resume" (continue an unfinished run of the same config from
    its files) or "skip" (it finished: eval.json is present).

    Nothing is deleted: with force=true an existing run is renamed to <dir>.old-<time> first. An unfinished
    run of a different config is an error (its differences are listed).
    """
    if not run_dir.exists() or not any(run_dir.iterdir()):
        return "new"
    if force:
        backup = run_dir.with_name(f"{run_dir.name}.old-{time.strftime('%Y%m%d-%H%M%S')}")
        run_dir.rename(backup)
        print(f"force=true: moved the existing run to {backup}")
        return "new"
    if (run_dir / "eval.json").exists():
        print(f"run {run_dir} already finished (eval.json present); skipping it (force=true retrains)")
        return "skip"
    if (run_dir / "checkpoint.pt").exists() or (run_dir / "metrics.jsonl").exists():
        cfg_path = run_dir / "config.yaml"
        if cfg is None or not cfg_path.is_file():
            raise BlindDexError(
                f"run directory {run_dir} holds an unfinished run without its config.yaml; pass force=true to move "
                f"it aside and start over, or choose another seed / runs_root")
        diff = config_differences(yaml.safe_load(cfg_path.read_text()), cfg)
        if diff:
            raise BlindDexError(
                f"run directory {run_dir} holds an unfinished run of another config (differs in {', '.join(diff[:6])}"
                f"{' ...' if len(diff) > 6 else ''}); pass force=true to move it aside, or choose another runs_root")
        return "resume"
    return "new"



def write_run_files(run_dir: Path, cfg: Mapping[str, Any]) -> None:
    """The resolved config and the git commit of the code that trains this run."""
    run_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(run_dir / "config.yaml", yaml.safe_dump(dict(cfg), sort_keys=False).encode())
    atomic_write_bytes(run_dir / "git.txt", (git_commit() + "\n").encode())


class MetricsLog:
    """Appends one JSON line per iteration to metrics.jsonl (flushed each line)."""

    def __init__(self, path: Path):
        self.path = path
        self._f = open(path, "a")

    def write(self, row: Mapping[str, Any]) -> None:
        self._f.write(json.dumps(row) + "\n")
        self._f.flush()

    def close(self) -> None:
        self._f.close()


def truncate_metrics(path: Path, last_iteration: int) -> int:
    """Keep the rows of metrics.jsonl up to `last_iteration` (a resumed run re-logs the rest); a line cut by a
    kill is dropped. Rewritten atomically; returns the number of rows kept."""
    if not path.exists():
        return 0
    kept = []
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if int(row.get("iteration", 0)) <= last_iteration:
            kept.append(line)
    atomic_write_bytes(path, "".join(line + "\n" for line in kept).encode())
    return len(kept)


def read_metrics(path: Path) -> list[dict[str, Any]]:
    """All rows of a metrics.jsonl."""
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def format_duration(seconds: float) -> str:
    seconds = max(0, int(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}h{m:02d}m" if h else f"{m}m{s:02d}s"


class Progress:
    """One console line per iteration: iteration, frames/s, key metrics, elapsed and ETA."""

    def __init__(self, total: int, stream=sys.stdout, first: int = 1):
        self.total, self.first = total, first  # `first` > 1 when a run resumes
        self.start = time.monotonic()
        self.stream = stream

    def line(self, it: int, fps: float, fields: Mapping[str, Any]) -> str:
        elapsed = time.monotonic() - self.start
        eta = elapsed / max(it - self.first + 1, 1) * (self.total - it)
        parts = [f"it {it:>{len(str(self.total))}}/{self.total}", f"{fps:,.0f} fps"]
        for key, value in fields.items():
            if value is None:
                continue
            parts.append(f"{key} {value:.4g}" if isinstance(value, float) else f"{key} {value}")
        parts.append(f"elapsed {format_duration(elapsed)}")
        parts.append(f"ETA {format_duration(eta)}")
        text = " | ".join(parts)
        print(text, file=self.stream, flush=True)
        return text


class WandbLogger:
    """Weights & Biases logging of the metrics rows (offline by default); never stops training."""

    def __init__(self, cfg: dict[str, Any], run_dir: Path):
        self.run = None
        lcfg = cfg["logger"]
        if lcfg["name"] != "wandb":
            return
        try:
            import wandb

            self.run = wandb.init(
                project=lcfg["project"], entity=lcfg.get("entity"), mode=lcfg["mode"], dir=str(run_dir),
                name=f"{cfg['task']['name']}-{cfg['variant']['name']}-s{cfg['seed']}", config=cfg,
                settings=wandb.Settings(console="off", silent=True),
            )
        except Exception as exc:  # a logger must never stop training
            log.warning("wandb could not start (%s); continuing with metrics.jsonl only", exc)

    def log(self, row: dict[str, Any], step: int) -> None:
        if self.run is not None:
            self.run.log(row, step=step)

    def finish(self) -> None:
        if self.run is not None:
            self.run.finish()
