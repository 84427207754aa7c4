"""Run directories: resolved config, git commit, metrics log, atomic checkpoints, console progress."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Mapping

import torch
import yaml

from blinddex.errors import CheckpointError

CHECKPOINT_FORMAT = "blinddex-checkpoint-1"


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


def save_checkpoint(path: Path, state: Mapping[str, Any]) -> None:
    """torch.save `state` (plus the format tag) atomically."""
    import io

    buf = io.BytesIO()
    torch.save({"format": CHECKPOINT_FORMAT, **state}, buf)
    atomic_write_bytes(path, buf.getvalue())


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Load a blinddex checkpoint; a missing, corrupt or foreign file raises CheckpointError naming it."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # torch raises several types for truncated / garbage files
        raise CheckpointError(f"checkpoint {path} is corrupt or unreadable ({type(exc).__name__}: {exc})") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"checkpoint {path} is not a blinddex checkpoint (format {CHECKPOINT_FORMAT})")
    return state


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
