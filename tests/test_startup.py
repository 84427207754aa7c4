"""The analysis commands (tables, plot, sweep, figures) run without importing the learner's or the simulator's
libraries: each is run in a fresh interpreter on a small run tree, and its sys.modules is read after `main`."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("torchrl", "mujoco", "tensordict", "mujoco_warp", "warp")


def _run_tree(root: Path) -> Path:
    """A finished-looking football run: config.yaml, metrics.jsonl (3 iterations), eval.json."""
    run = root / "football" / "privileged" / "seed0"
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump({"task": {"name": "football"}, "variant": {"name": "privileged"},
                                                     "seed": 0, "train": {"iterations": 3}}))
    rows = [{"iteration": i, "frames": 64 * i, "episodes": 2, "episode/length": 10.0 * i, "episode/survived": 0.5,
             "episode/success": 0.0, "mean_reward": 0.1 * i} for i in (1, 2, 3)]
    (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (run / "eval.json").write_text(json.dumps({"episodes": 8, "success": 0.0, "survived": 0.5}))
    return run


@pytest.mark.parametrize("command,args", [
    ("tables", ["{root}"]),
    ("plot", ["{run}", "out={tmp}/curve.png"]),
    ("sweep", [str(REPO / "sweeps" / "football.yaml"), "dry_run=true", "seeds=0"]),
    ("figures", ["{root}", "out={tmp}/figs"]),
])
def test_analysis_command_runs_without_torchrl_or_mujoco(tmp_path, command, args):
    root = tmp_path / "runs"
    run = _run_tree(root)
    argv = [a.format(root=root, run=run, tmp=tmp_path) for a in args]
    script = textwrap.dedent(f"""
        import json, sys
        import blinddex.{command} as m
        try:
            m.main({argv!r})
        except SystemExit as exc:
            if exc.code not in (None, 0):
                raise
        print("MODULES=" + json.dumps(sorted(k for k in {HEAVY!r} if k in sys.modules)))
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    line = next(x for x in proc.stdout.splitlines() if x.startswith("MODULES="))
    assert json.loads(line[len("MODULES="):]) == [], f"blinddex.{command} imported {line}"


def test_the_startup_check_can_fail(tmp_path):
    """The same probe sees a heavy import where there is one (the training entry point)."""
    script = "import sys, blinddex.train; print(sorted(k for k in ('torchrl', 'mujoco') if k in sys.modules))"
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "torchrl" in proc.stdout
