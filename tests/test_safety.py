"""Runs that cannot lose data: one writer per run directory, diverging physics caught, every bad value one line
and exit status 2 before anything is written, config.yaml true after a resume, no leftovers."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
import yaml
from conftest import assert_clean_error, call, run

SMOKE = ["scale=smoke", "logger=none"]


def _popen(*args: str, cwd: Path) -> subprocess.Popen:
    env = {**os.environ, "WANDB_SILENT": "true"}
    return subprocess.Popen([sys.executable, "-m", *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)


def _wait_for(predicate, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        time.sleep(0.05)
    raise TimeoutError("condition not reached")


def _rows(run_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]


def _listing(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


# ---------------------------------------------------------------------------- one writer per run directory
def test_second_training_on_a_run_dir_is_refused_and_the_first_keeps_its_files(tmp_path):
    args = ["blinddex.train", *SMOKE, "train.iterations=2000", "train.checkpoint_every=5", "eval.episodes=2",
            f"runs_root={tmp_path}"]
    run_dir = tmp_path / "locomotion" / "imu_pe" / "seed0"
    first = _popen(*args, cwd=tmp_path)
    try:
        _wait_for(lambda: (run_dir / "metrics.jsonl").exists() and len(_rows(run_dir)) >= 3, first)
        second = call(*args, cwd=tmp_path)
        assert_clean_error(second, f"run directory {run_dir} is in use by pid {first.pid}", "nothing was changed")
        evaluation = call("blinddex.evaluate", f"run={run_dir}", "episodes=2", cwd=tmp_path)
        assert_clean_error(evaluation, "is in use by pid", str(first.pid))
        assert first.poll() is None
    finally:
        first.send_signal(signal.SIGTERM)  # the first checkpoints at the end of its iteration and stops
        first.wait(timeout=120)
    assert first.returncode == 128 + signal.SIGTERM, first.stderr.read()[-2000:]
    iterations = [r["iteration"] for r in _rows(run_dir)]
    assert iterations == list(range(1, len(iterations) + 1))  # one writer: contiguous, nothing twice
    assert torch.load(run_dir / "checkpoint.pt", weights_only=False)["iteration"] == iterations[-1]
    assert f"signal {int(signal.SIGTERM)}: checkpointed iteration {iterations[-1]}" in (run_dir / "train.log").read_text()
    assert not (run_dir / "eval.json").exists()


def test_lock_is_released_by_kill_9_and_refuses_while_held(tmp_path):
    run_dir = tmp_path / "locomotion" / "imu_pe" / "seed0"
    code = ("import sys, time; from blinddex.runs import RunLock; RunLock.acquire(sys.argv[1]); "
            "print('locked', flush=True); time.sleep(600)")
    holder = subprocess.Popen([sys.executable, "-c", code, str(run_dir)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        before = _listing(tmp_path)
        proc = call("blinddex.train", *SMOKE, f"runs_root={tmp_path}", cwd=tmp_path)
        assert_clean_error(proc, "is in use by pid", str(holder.pid))
        assert _listing(tmp_path) == before  # nothing written, nothing removed
    finally:
        holder.kill()  # SIGKILL: the OS drops the lock with the process
        holder.wait()
    proc = call("blinddex.train", *SMOKE, "train.iterations=1", "eval.episodes=2", f"runs_root={tmp_path}",
                cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (run_dir / "eval.json").exists()


def test_run_lock_is_reentrant_and_exclusive(tmp_path):
    from blinddex.runs import RunLock, RunLockedError

    outer = RunLock.acquire(tmp_path / "run")
    inner = RunLock.acquire(tmp_path / "run")  # the final evaluation inside training
    assert inner is outer
    inner.release()
    code = "import sys; from blinddex.runs import RunLock; RunLock.acquire(sys.argv[1])"
    other = subprocess.run([sys.executable, "-c", code, str(tmp_path / "run")], capture_output=True, text=True)
    assert other.returncode == 1 and "RunLockedError" in other.stderr and f"pid {os.getpid()}" in other.stderr
    outer.release()
    other = subprocess.run([sys.executable, "-c", code, str(tmp_path / "run")], capture_output=True, text=True)
    assert other.returncode == 0, other.stderr
    assert issubclass(RunLockedError, Exception)


# ---------------------------------------------------------------------------- diverging physics
def test_diverging_run_counts_failures_and_nothing_non_finite_reaches_the_networks(tmp_path):
    proc = call("blinddex.train", *SMOKE, "robot.option.timestep=0.05", "train.max_diverged_frac=1",
                "eval.episodes=4", f"runs_root={tmp_path}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run_dir = tmp_path / "locomotion" / "imu_pe" / "seed0"
    rows = _rows(run_dir)
    assert all(r["sim_failures"] > 0 and r["episode/diverged"] > 0 for r in rows)
    assert "sim_fail" in (run_dir / "train.log").read_text()  # the progress lines, as the console showed them
    for r in rows:  # bounded numbers only: the diverged states never reach rewards, losses or statistics
        for key in ("mean_reward", "loss_critic", "loss_objective", "kl", "estimator/loss"):
            assert math.isfinite(r[key]) and abs(r[key]) < 1e9, (key, r[key])
    tensors = list(_tensors(torch.load(run_dir / "checkpoint.pt", weights_only=False)))
    assert tensors and all(torch.isfinite(t).all() for t in tensors)  # networks, normalizers, optimizer state
    assert (run_dir / "mujoco.log").read_text().count("Nan, Inf or huge value") > 0
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()  # MuJoCo's log is the run's, not the working directory's
    ev = json.loads((run_dir / "eval.json").read_text())["metrics"]
    assert ev["survival_pct"] <= 100.0 - ev["diverged_pct"]  # a diverged episode never survives


def _tensors(obj):
    if isinstance(obj, torch.Tensor):
        if obj.is_floating_point():
            yield obj
    elif isinstance(obj, dict):
        for v in obj.values():
            yield from _tensors(v)
    elif isinstance(obj, (list, tuple)):
        for v in obj:
            yield from _tensors(v)


def test_too_many_diverged_envs_stop_training_with_one_line(tmp_path):
    proc = call("blinddex.train", *SMOKE, "robot.option.timestep=0.05", f"runs_root={tmp_path}", cwd=tmp_path)
    assert_clean_error(proc, "the simulation diverged in", "train.max_diverged_frac=0.05", "mujoco.log")
    assert proc.returncode == 2


# ---------------------------------------------------------------------------- every bad value: one line, exit 2
@pytest.fixture(scope="module")
def bad_inputs(tmp_path_factory, smoke_runs):
    """A finished run, and files a user can get wrong: a corrupt config.yaml, an eval.json whose metrics is a
    list, sweep files with bad seeds / a stage without variants / an unknown task."""
    import shutil

    root = tmp_path_factory.mktemp("bad")
    done = smoke_runs.copy(smoke_runs("locomotion", "imu_pe"), root / "done" / "locomotion" / "imu_pe" / "seed0")
    corrupt = root / "corrupt"
    shutil.copytree(done, corrupt)
    (corrupt / "config.yaml").write_text("task: [unclosed\n")
    (corrupt / "eval.json").unlink()
    listed = root / "tables" / "locomotion" / "imu_pe" / "seed0"
    listed.mkdir(parents=True)
    ev = json.loads((done / "eval.json").read_text())
    (listed / "eval.json").write_text(json.dumps({**ev, "metrics": [1, 2]}))
    (root / "a_file").write_text("not a directory")
    sweeps = {"seeds": "task: locomotion\nseeds: a-b\nstages:\n  - variants: [imu_pe]\n",
              "stage": "task: locomotion\nseeds: 0-1\nstages:\n  - {}\n",
              "task": "task: walk\nseeds: 0-1\nstages:\n  - variants: [imu_pe]\n"}
    for name, text in sweeps.items():
        (root / f"sweep_{name}.yaml").write_text(text)
    return root


T = ("blinddex.train", *SMOKE)
BAD = [  # (command, fragments of the one error line); {root} is the fixture's directory
    ((*T, "env.num_envs=0"), ["env.num_envs=0", ">= 1"]),
    ((*T, "env.num_envs=-4"), ["env.num_envs=-4", ">= 1"]),
    ((*T, "env.num_envs=abc"), ["env.num_envs", "'abc'"]),
    ((*T, "train.checkpoint_every=0"), ["train.checkpoint_every=0"]),
    ((*T, "eval.episodes=0"), ["eval.episodes=0"]),
    ((*T, "train.iterations=0"), ["train.iterations=0"]),
    ((*T, "train.iterations=-3"), ["train.iterations=-3"]),
    ((*T, "train.max_diverged_frac=1.5"), ["train.max_diverged_frac=1.5", "[0, 1]"]),
    ((*T, "seed=a-b"), ["seed", "'a-b'"]),
    ((*T, "seed=1.5"), ["seed", "'1.5'"]),
    ((*T, "seed=-1"), ["seed=-1", ">= 0"]),
    ((*T, "--bogus"), ["unknown option '--bogus'"]),
    ((*T, "train.bogus=1"), ["train.bogus"]),
    ((*T, "variant=blind_se"), ["does not support variant 'blind_se'"]),
    ((*T, "device=tpu"), ["device=tpu is not allowed", "auto, cpu, cuda"]),
    ((*T, "run_dir={root}/a_file"), ["run_dir=", "a_file", "is a file"]),
    ((*T, "runs_root={root}/a_file/runs"), ["cannot be created", "a_file is a file"]),
    ((*T, "-m", "seed=0,1", "runs_root={root}/a_file/runs"), ["runs_root=", "a_file is a file"]),
    ((*T, "run_dir={root}/corrupt"), ["run config", "corrupt/config.yaml", "corrupt"]),
    (("blinddex.evaluate",), ["evaluate needs the run"]),
    (("blinddex.evaluate", "run={root}/done/locomotion/imu_pe/seed0", "episodes=0"), ["episodes=0", ">= 1"]),
    (("blinddex.evaluate", "run={root}/done/locomotion/imu_pe/seed0", "max_envs=0"), ["max_envs=0", ">= 1"]),
    (("blinddex.evaluate", "run={root}/corrupt", "episodes=2"), ["run config", "corrupt/config.yaml"]),
    (("blinddex.evaluate", "run={root}/nowhere"), ["not a blinddex run directory"]),
    (("blinddex.tables", "{root}/nowhere"), ["is not a directory"]),
    (("blinddex.tables", "{root}", "--format", "xml"), ["--format", "invalid choice"]),
    (("blinddex.sweep", "{root}/sweep_seeds.yaml", "--dry-run"), ["sweep_seeds.yaml", "malformed seeds 'a-b'"]),
    (("blinddex.sweep", "{root}/sweep_stage.yaml", "--dry-run"), ["stage 1 needs variants"]),
    (("blinddex.sweep", "{root}/sweep_task.yaml", "--dry-run"), ["unknown task 'walk'", "locomotion"]),
    (("blinddex.render", "--frames", "0"), ["--frames", "must be > 0"]),
    (("blinddex.render", "--seconds", "-1"), ["--seconds", "must be > 0"]),
    (("blinddex.render", "--task", "walk"), ["unknown task 'walk'"]),
    (("blinddex.plot", "{root}/nowhere"), ["metrics.jsonl"]),
]


# each kind of entry point once in a fresh interpreter (Hydra: train, evaluate; argparse: tables, render); every
# case in this process (the same main(), without the interpreter's start-up)
REAL = {("blinddex.train", *SMOKE, "env.num_envs=0"), ("blinddex.evaluate",), ("blinddex.tables", "{root}/nowhere"),
        ("blinddex.render", "--frames", "0")}


@pytest.mark.parametrize("command,fragments", BAD, ids=[" ".join(c[1:]) for c, _ in BAD])
def test_bad_value_is_one_line_and_exit_2_and_writes_nothing(bad_inputs, command, fragments):
    root = bad_inputs
    before = _listing(root)
    proc = (run if command in REAL else call)(*(c.format(root=root) for c in command), cwd=root)
    assert_clean_error(proc, *fragments)
    assert proc.returncode == 2, proc.stderr
    assert _listing(root) == before  # nothing written (and no run directory created)
    assert not (root / "runs").exists()


def test_tables_lists_every_skipped_file(bad_inputs):
    proc = call("blinddex.tables", str(bad_inputs / "tables"), cwd=bad_inputs)
    assert proc.returncode == 0, proc.stderr
    assert "skipped" in proc.stdout and "it needs a 'metrics' mapping" in proc.stdout


# ---------------------------------------------------------------------------- resume keeps the record true
def test_resume_records_changed_keys_and_never_shortens_a_run(tmp_path):
    base = ["blinddex.train", *SMOKE, "eval.enabled=false", f"runs_root={tmp_path}"]
    run_dir = tmp_path / "locomotion" / "imu_pe" / "seed0"
    assert call(*base, "train.iterations=2", cwd=tmp_path).returncode == 0
    (run_dir / ".checkpoint.pt.tmp4242").write_bytes(b"left by a killed writer")
    proc = call(*base, "train.iterations=4", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert not (run_dir / ".checkpoint.pt.tmp4242").exists()  # stale temp files go on the next start
    # the envs restart together: every one gets a staggered first time-out (test_env: what staggering does)
    assert "8 of 8 envs start with a staggered time-out" in proc.stdout, proc.stdout[-2000:]
    cfg = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert cfg["train"]["iterations"] == 4
    assert cfg["history"] == [{"iteration": 2, "changed": {"train.iterations": [2, 4]}}]
    # asked for fewer than it has: it says so, keeps its 4 iterations, and the evaluation is of iteration 4
    proc = call("blinddex.train", *SMOKE, "eval.episodes=2", "train.iterations=3", f"runs_root={tmp_path}",
                cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "past train.iterations=3" in proc.stdout and "keeps its 4 iterations" in proc.stdout
    cfg = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert cfg["train"]["iterations"] == 4 and cfg["eval"]["enabled"] is True
    assert cfg["history"][-1] == {"iteration": 4, "changed": {"eval.enabled": [False, True],
                                                               "eval.episodes": [8, 2]}}
    assert json.loads((run_dir / "eval.json").read_text())["iteration"] == 4
    assert [r["iteration"] for r in _rows(run_dir)] == [1, 2, 3, 4]


# ---------------------------------------------------------------------------- no leftovers
def test_refused_start_leaves_no_directory(tmp_path):
    proc = call("blinddex.train", *SMOKE, "task=football", "variant=distilled", f"runs_root={tmp_path}/runs",
                cwd=tmp_path)
    assert_clean_error(proc, "teacher")
    assert not (tmp_path / "runs").exists()  # Hydra made runs/football/distilled/seed0: removed again
    (tmp_path / "mine").mkdir()  # a directory that was there before is kept, even empty
    proc = call("blinddex.train", *SMOKE, "task=football", "variant=distilled", f"run_dir={tmp_path}/mine",
                cwd=tmp_path)
    assert_clean_error(proc, "teacher")
    assert (tmp_path / "mine").is_dir() and not any((tmp_path / "mine").iterdir())


def test_atomic_write_leaves_no_temp_file_on_failure(tmp_path, monkeypatch):
    from blinddex import runs

    def broken_replace(src, dst):
        raise OSError("disk full (test)")

    monkeypatch.setattr(runs.os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        runs.atomic_write_bytes(tmp_path / "checkpoint.pt", b"x" * 100)
    assert list(tmp_path.iterdir()) == []


_PIPED = """
import subprocess, sys, time
from blinddex.errors import exit_on_user_error
@exit_on_user_error
def main(mode):
    if mode == "rows":
        for i in range(200000):
            print("row", i)
    elif mode == "buffered":  # the last output is still in the buffer when main returns
        print("row 0")
        sys.stdout.flush()
        time.sleep(0.5)
        print("x" * 100)
    else:  # a broken pipe that is not stdout's: a child that exits without reading
        child = subprocess.Popen(["true"], stdin=subprocess.PIPE)
        child.wait()
        print("row 0", flush=True)
        child.stdin.write(b"y" * 200000)
        child.stdin.flush()
main(sys.argv[1])
"""


@pytest.mark.parametrize("mode, quiet", [("rows", True), ("buffered", True), ("child", False)])
def test_output_piped_into_a_reader_that_stops_early_ends_quietly(mode, quiet):
    # `python -m blinddex.plot RUN --table | head -1`: the entry-point guard turns stdout's broken pipe into exit 1;
    # any other broken pipe keeps its traceback
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # block-buffered, as in a shell pipe
    proc = subprocess.Popen([sys.executable, "-c", _PIPED, mode], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env)
    assert proc.stdout.readline() == b"row 0\n"
    if quiet:
        proc.stdout.close()  # the reader stops, as `head -1` does
    else:
        proc.stdout.read()  # stdout's reader stays to the end: the child's pipe is the one that breaks
    stderr = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 1
    assert ("Traceback" not in stderr and "BrokenPipe" not in stderr) == quiet, stderr
