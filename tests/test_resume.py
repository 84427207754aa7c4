"""Preemption-safe runs: kill -9 and resume, SIGTERM checkpoints and exits, range expansion, sweeps."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from conftest import REPO, assert_clean_error, call, compose_train, run

from blinddex.config import expand_ranges
from blinddex.errors import ConfigError

ITS = 12
ARGS = ["task=football", "variant=blind_nose", "scale=smoke", "logger=none", f"train.iterations={ITS}",
        "train.checkpoint_every=4", "eval.episodes=2"]


def _start(root: Path) -> subprocess.Popen:
    env = {**os.environ, "WANDB_SILENT": "true"}
    return subprocess.Popen([sys.executable, "-m", "blinddex.train", *ARGS, f"runs_root={root}"], cwd=root,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _wait_rows(path: Path, rows: int, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists() and len(path.read_text().splitlines()) >= rows:
            return
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        time.sleep(0.05)
    raise TimeoutError(f"{path} did not reach {rows} rows")


def _iterations(run_dir: Path) -> list[int]:
    return [json.loads(line)["iteration"] for line in (run_dir / "metrics.jsonl").read_text().splitlines()]


def test_kill_9_then_resume_continues_from_the_checkpoint(tmp_path):
    run_dir = tmp_path / "football" / "blind_nose" / "seed0"
    proc = _start(tmp_path)
    _wait_rows(run_dir / "metrics.jsonl", 6, proc)
    proc.kill()  # SIGKILL: no handler runs
    proc.wait()
    ckpt_it = torch.load(run_dir / "checkpoint.pt", weights_only=False)["iteration"]
    assert ckpt_it >= 4 and ckpt_it % 4 == 0 and not (run_dir / "eval.json").exists()
    done = call("blinddex.train", *ARGS, f"runs_root={tmp_path}", cwd=tmp_path)  # the resume, in this process
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"resuming {run_dir} from iteration {ckpt_it}" in done.stdout
    assert _iterations(run_dir) == list(range(1, ITS + 1))  # as an uninterrupted run: continuous, no duplicates
    assert torch.load(run_dir / "checkpoint.pt", weights_only=False)["iteration"] == ITS
    assert (run_dir / "eval.json").exists()
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert rows[-1]["frames"] == ITS * 8 * 8  # frames count on from the checkpoint


# submitit's time-limit signal; SIGTERM (preemption) checkpoints and exits the same way: test_safety's second-
# training test ends its first run with it and checks the exit status, the checkpoint and train.log
@pytest.mark.parametrize("sig", [signal.SIGUSR2])
def test_a_preemption_signal_checkpoints_at_the_iteration_and_exits(tmp_path, sig):
    run_dir = tmp_path / "football" / "blind_nose" / "seed0"
    proc = _start(tmp_path)
    _wait_rows(run_dir / "metrics.jsonl", 3, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig, err[-2000:]
    logged = _iterations(run_dir)
    assert torch.load(run_dir / "checkpoint.pt", weights_only=False)["iteration"] == logged[-1] < ITS
    done = call("blinddex.train", *ARGS, f"runs_root={tmp_path}", cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    assert _iterations(run_dir) == list(range(1, ITS + 1))
    # train.log holds what both processes printed about the run: progress, the signal, the resume, the evaluation
    log = (run_dir / "train.log").read_text()
    assert f"signal {int(sig)}: checkpointed iteration {logged[-1]}" in log
    assert f"resuming {run_dir} from iteration {logged[-1]}" in log
    assert f"it {ITS}/{ITS} |" in log and "evaluation (2 episodes)" in log


def test_an_unfinished_run_of_another_config_is_not_resumed(tmp_path):
    run_dir = tmp_path / "football" / "blind_nose" / "seed0"
    assert call("blinddex.train", *ARGS, "train.iterations=2", "eval.enabled=false", f"runs_root={tmp_path}",
                cwd=tmp_path).returncode == 0  # unfinished: no eval.json
    before = (run_dir / "metrics.jsonl").read_text()
    other = call("blinddex.train", *ARGS, "train.iterations=2", "eval.enabled=false", "algo.lr=1e-3",
                 f"runs_root={tmp_path}", cwd=tmp_path)
    assert_clean_error(other, "another config", "algo.lr", "force=true")
    assert (run_dir / "metrics.jsonl").read_text() == before


def test_range_expansion():
    assert expand_ranges(["-m", "seed=0-4", "variant=blind_se,blind_nose"]) == [
        "-m", "seed=0,1,2,3,4", "variant=blind_se,blind_nose"]
    assert expand_ranges(["seed=3"]) == ["seed=3"]
    assert expand_ranges(["seed=0,2-4,9"]) == ["seed=0,2,3,4,9"]
    assert expand_ranges(["seed=range(0,5)", "algo.lr=1e-4", "d=-3"]) == ["seed=range(0,5)", "algo.lr=1e-4", "d=-3"]
    for bad in ("seed=4-1", "seed=1-2-3", "seed=3-"):
        with pytest.raises(ConfigError, match="malformed range"):
            expand_ranges([bad])


def test_a_malformed_seed_range_is_refused_before_hydra_runs(tmp_path):
    # the range that works (seed=0-1 in a multirun): test_cli's multirun
    assert_clean_error(call("blinddex.train", "-m", "seed=4-1", cwd=tmp_path), "malformed range", "4-1")
    assert not any(tmp_path.iterdir())


def test_sweep_cli_takes_flags_anywhere_narrows_the_grid_and_shows_dependencies(tmp_path):
    proc = run("blinddex.sweep", str(REPO / "sweeps" / "football.yaml"), "hydra/launcher=slurm", "seeds=0-1",
               "--dry-run", "variants=privileged,distilled", "scale=smoke", cwd=tmp_path)  # a fresh interpreter once
    assert proc.returncode == 0, proc.stderr
    listed = [line.split()[0] for line in proc.stdout.splitlines() if line.startswith("  ")]
    assert listed == ["football/privileged/seed0", "football/privileged/seed1", "football/distilled/seed0",
                      "football/distilled/seed1"]
    assert "football/distilled/seed1   after football/privileged/seed1 (its job)" in proc.stdout
    assert proc.stdout.count("hydra.launcher.wait=false") == 2  # Slurm: submit every stage, do not wait
    assert "seeds=" not in proc.stdout and "variants=" not in proc.stdout  # narrowing keys are not train overrides
    assert "seed=0,1 " in proc.stdout
    waited = call("blinddex.sweep", str(REPO / "sweeps" / "football.yaml"), "--wait", "--dry-run",
                 "hydra/launcher=slurm", cwd=tmp_path)
    assert "hydra.launcher.wait=false" not in waited.stdout and "waiting for every job" in waited.stdout
    for bad, fragment in (("seeds=7", "seed(s) [7] are not in"), ("variants=imu_pe", "imu_pe is not a variant")):
        assert_clean_error(call("blinddex.sweep", str(REPO / "sweeps" / "football.yaml"), bad, "--dry-run",
                                cwd=tmp_path), fragment)


@pytest.mark.parametrize("name,jobs,stages", [
    ("walking", 15, 1), ("football", 20, 2), ("skateboard", 20, 2), ("suitcase", 30, 2)])
def test_each_sweep_files_dry_run_lists_its_jobs(tmp_path, name, jobs, stages):
    proc = call("blinddex.sweep", str(REPO / "sweeps" / f"{name}.yaml"), "--dry-run", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert f"{jobs} jobs in {stages} stage(s)" in proc.stdout
    listed = [line for line in proc.stdout.splitlines() if line.startswith("  ")]
    assert len(listed) == jobs and len(set(listed)) == jobs
    assert "scale=paper" in proc.stdout
    if stages == 2:  # the students come after their teachers
        stage2 = proc.stdout.split("stage 2")[1]
        assert "variant=distilled" in stage2 and all("distilled" in j for j in stage2.splitlines()[1:] if j)
    assert not list(tmp_path.iterdir())  # a dry run writes nothing


def test_slurm_preset_composes(tmp_path):
    proc = call("blinddex.train", "hydra/launcher=slurm", "task=football", "variant=blind_nose", "--cfg", "hydra",
                cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "SlurmLauncher" in proc.stdout and "signal_delay_s: 120" in proc.stdout
    assert "array_parallelism: 20" in proc.stdout
    # the request follows the run (resolved values: tests/test_slurm.py)
    assert "gpus_per_node: ${blinddex_gpus:${device}}" in proc.stdout
    assert "cpus_per_task: ${blinddex_cpus:${env.nthread}}" in proc.stdout


def test_submitit_local_launcher_runs_a_smoke_job(tmp_path):
    proc = run("blinddex.train", "-m", "hydra/launcher=submitit_local", "task=football", "variant=blind_nose",
               "scale=smoke", "logger=none", "eval.episodes=2", f"runs_root={tmp_path}", cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ev = json.loads((tmp_path / "football" / "blind_nose" / "seed0" / "eval.json").read_text())
    assert ev["episodes"] == 2


def test_a_config_from_before_a_key_was_added_still_resumes():
    """An unfinished run whose config.yaml predates `env.backend` / `env.warp` / `algo.adaptive_from` /
    `algo.min_lr` trained with their (then implicit) defaults: the same config today is not a difference; a
    changed value of such a key is."""
    from blinddex.runs import ADDED_KEYS, config_differences

    new = compose_train("task=locomotion")
    old = {k: dict(v) if isinstance(v, dict) else v for k, v in new.items()}
    old["env"] = {k: v for k, v in new["env"].items() if k not in ("backend", "warp")}
    old["algo"] = {k: v for k, v in new["algo"].items() if k not in ("adaptive_from", "min_lr")}
    assert {new["env"]["backend"], new["algo"]["adaptive_from"]} == {ADDED_KEYS["env.backend"], 1}
    assert config_differences(old, new) == []
    warp = {**new, "env": {**new["env"], "backend": "warp"}}
    assert config_differences(old, warp) == ["env.backend"]


def test_a_football_config_from_before_the_spawn_curriculum_still_resumes():
    """Football's `task.ball.spawn.first` / `ramp_iterations`, `curriculum.spawn_ramp_iterations` and the reverse
    curriculum's keys came later:
    an older football config.yaml without them is the same config; the task default applies to football only."""
    import copy

    from blinddex.runs import config_differences

    new = compose_train("task=football")
    old = copy.deepcopy(new)
    for key in ("first", "ramp_iterations"):
        del old["task"]["ball"]["spawn"][key]
    del old["curriculum"]["spawn_ramp_iterations"]
    del old["task"]["ball"]["on_foot"], old["task"]["ball"]["start_on_foot"]  # the reverse curriculum's, later
    del old["curriculum"]["start_on_object"], old["task"]["rewards"]["foot_lift_near_ball"]
    del old["curriculum"]["object_damping"], old["task"]["ball"]["slow_ball"]  # the slow ball's, later still
    del old["task"]["rewards"]["foot_ball_contact"]["min_sole_height"]  # the touch-from-above gate, later still
    del old["curriculum"]["balance_assist"], old["task"]["balance_assist"]  # the balance assist's, later still
    del old["task"]["ball"]["slow_ball_gate"]  # the slow ball's gate, later still
    assert config_differences(old, new) == []
    moved = copy.deepcopy(new)
    moved["task"]["ball"]["spawn"]["first"] = [0.3, -0.12]
    assert config_differences(old, moved) == ["task.ball.spawn.first"]
    walking = compose_train("task=locomotion")
    assert config_differences(copy.deepcopy(walking), walking) == []
    assert "task.ball.spawn.first" in config_differences(walking, new)  # another task is still another config


@pytest.mark.parametrize("task, obj, first, moved_first", [
    ("suitcase", "case", [0.48, -0.10], [0.5, -0.10]), ("skateboard", "board", [0.6, 0.0], [0.65, 0.0])])
def test_a_config_from_before_its_spawn_curriculum_and_harness_still_resumes(task, obj, first, moved_first):
    """Suitcase's and skateboard's `task.<object>.spawn.first` and `ramp_iterations`, and their balance assist
    (`task.balance_assist`, `curriculum.balance_assist`), came later: an older config.yaml without them is the
    same config, unless `first` is moved."""
    import copy

    from blinddex.runs import config_differences

    new = compose_train(f"task={task}")
    assert new["task"][obj]["spawn"]["first"] == first
    old = copy.deepcopy(new)
    del old["task"][obj]["spawn"]["first"], old["task"][obj]["spawn"]["ramp_iterations"]
    del old["task"]["balance_assist"], old["curriculum"]["balance_assist"]
    assert config_differences(old, new) == []
    moved = copy.deepcopy(new)
    moved["task"][obj]["spawn"]["first"] = moved_first
    assert config_differences(old, moved) == [f"task.{obj}.spawn.first"]


def test_an_older_skateboard_config_without_the_starts_on_the_deck_resumes_and_builds(tmp_path):
    """`task.board.on_deck` and `start_on_deck` came later: an older skateboard config.yaml without them is the same
    config, and read back (`read_run_config`) it gets the section with its defaults, so its env still builds."""
    import copy

    import yaml

    from blinddex.envs import make_env
    from blinddex.runs import config_differences, read_run_config

    new = compose_train("task=skateboard", "variant=privileged")
    old = copy.deepcopy(new)
    del old["task"]["board"]["on_deck"], old["task"]["board"]["start_on_deck"]
    assert config_differences(old, new) == []
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(old))
    read = read_run_config(tmp_path)
    assert read["task"]["board"]["on_deck"] == new["task"]["board"]["on_deck"]
    assert read["task"]["board"]["start_on_deck"] is None
    make_env(read, num_envs=1, seed=0, nthread=1).close()


def test_progress_eta_follows_the_recent_pace(monkeypatch):
    """The ETA is the remaining iterations x the mean of the last `window` iteration times: a run that was slow
    (or paused) early is not predicted at its old pace."""
    import io

    from blinddex import runs

    clock = [100.0]
    monkeypatch.setattr(runs.time, "monotonic", lambda: clock[0])
    progress = runs.Progress(total=100, stream=io.StringIO(), first=11, window=4)  # a run resumed at iteration 11
    clock[0] += 60.0  # a slow first iteration (start-up, a pause): 60 s
    assert progress.line(11, 1.0, {}).endswith("ETA 1h29m")  # 89 iterations left at 60 s (only one seen)
    for it in range(12, 16):  # then 2 s each
        clock[0] += 2.0
        text = progress.line(it, 1.0, {})
    # iterations 12-15 are the window: 2 s each, 85 left -> 170 s (the all-time mean would give 68 s x 85 / 5)
    assert text.endswith("elapsed 1m08s | ETA 2m50s"), text
    clock[0] += 10.0  # one 10 s iteration: window 13-16 = (2 + 2 + 2 + 10) / 4 = 4 s, 84 left
    assert progress.line(16, 1.0, {}).endswith("ETA 5m36s")


# ---------------------------------------------------------------------------- fork_from: a branch from a checkpoint
FORK = ["blinddex.train", "task=football", "variant=privileged", "scale=smoke", "logger=none", "eval.enabled=false",
        "algo.schedule=fixed"]


@pytest.fixture(scope="module")
def fork_source_run(tmp_path_factory):
    """A finished 2-iteration run (its checkpoint at 2) that the fork tests branch from."""
    root = tmp_path_factory.mktemp("fork_source")
    proc = call(*FORK, f"run_dir={root / 'run'}", cwd=root)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return root / "run"


def _files(run_dir: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in run_dir.iterdir() if p.is_file()}


def test_a_fork_goes_on_from_the_sources_checkpoint_with_its_own_config(fork_source_run, tmp_path):
    import yaml

    source, fork = fork_source_run, tmp_path / "fork"
    before = _files(source)
    proc = call(*FORK, f"run_dir={fork}", f"fork_from={source}", "train.iterations=4", "algo.lr=1e-4",
                "algo.entropy_coef=0.02", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert _files(source) == before  # the source untouched
    rows = [json.loads(line) for line in (fork / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [1, 2, 3, 4]
    assert (fork / "metrics.jsonl").read_text().splitlines()[:2] == (source / "metrics.jsonl").read_text().splitlines()
    assert [r["lr"] for r in rows] == [3e-4, 3e-4, 1e-4, 1e-4]  # the optimizer steps with the fork's lr
    cfg = yaml.safe_load((fork / "config.yaml").read_text())
    entry = cfg["history"][-1]
    assert (entry["iteration"], entry["forked_from"], entry["commit"]) == (
        2, str(source.resolve()), (source / "git.txt").read_text().strip())
    assert entry["changed"]["algo.lr"] == [3e-4, 1e-4] and entry["changed"]["algo.entropy_coef"][1] == 0.02
    assert entry["changed"]["train.iterations"] == [2, 4]
    assert cfg["fork_from"] == str(source) and cfg["algo"]["lr"] == 1e-4
    assert "forked" in (fork / "train.log").read_text() and "fork: lr 0.0003 -> 0.0001 (algo.lr, the KL rule not acting" in proc.stdout
    # started again longer: it resumes from its own files; the fork is not applied a second time
    proc = call(*FORK, f"run_dir={fork}", f"fork_from={source}", "train.iterations=5", "algo.lr=1e-4",
                "algo.entropy_coef=0.02", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    cfg = yaml.safe_load((fork / "config.yaml").read_text())
    assert cfg["history"][-1] == {"iteration": 4, "changed": {"train.iterations": [4, 5]}}
    assert sum("forked_from" in h for h in cfg["history"]) == 1 and _iterations(fork) == [1, 2, 3, 4, 5]


def test_a_fork_that_cannot_be_made_is_refused_and_writes_nothing(fork_source_run, tmp_path):
    from blinddex.runs import fork_source

    src = fork_source_run
    before = _files(src)
    for args, says in [
        (["task=suitcase"], f"fork_from={src}: that run is task=football, this one task=suitcase"),
        (["train.iterations=2"], "its checkpoint is at iteration 2; train.iterations=2 must be larger"),
        (["algo.actor_hidden=[16,16]"], "does not fit this run"),  # found when the copy loads
    ]:
        proc = call(*FORK, "train.iterations=4", f"run_dir={tmp_path}/fork", f"fork_from={src}", *args, cwd=tmp_path)
        assert_clean_error(proc, says)
        assert proc.returncode == 2 and _files(src) == before
        fork = tmp_path / "fork"  # nothing of a fork that did not load: no config, checkpoint or metrics
        assert not fork.exists() or not ({"config.yaml", "checkpoint.pt", "metrics.jsonl"} & set(_files(fork)))
        assert not fork.exists() or not [p for p in fork.iterdir() if ".tmp" in p.name]
    for overrides, says in [
        ([f"fork_from={tmp_path}/nowhere"], "not a run directory with a checkpoint"),
        ([f"fork_from={src}", f"init_from={src}"], "cannot be given with it"),
        ([f"fork_from={src}", "variant=blind_nose"], "that run is variant=privileged, this one variant=blind_nose"),
        ([f"fork_from={src}", "seed=1"], "that run is seed=0, this one seed=1"),
    ]:
        cfg = compose_train("task=football", "variant=privileged", "train.iterations=4", *overrides)
        with pytest.raises(ConfigError, match=re.escape(says)):
            fork_source(cfg, tmp_path / "fresh")
    # its own directory, or one that holds another run, is no fork (without fork_from that run just resumes)
    with pytest.raises(ConfigError, match=re.escape(f"{src} already holds a run; a fork starts a new run_dir")):
        fork_source(compose_train("task=football", f"fork_from={src}", "train.iterations=4"), src)
    with pytest.raises(ConfigError, match="that is this run's own directory"):
        fork_source(compose_train("task=football", f"fork_from={src}", "train.iterations=4", "force=true"), src)
    assert fork_source(compose_train("task=football"), src) is None
    assert fork_source(compose_train("task=football"), tmp_path / "fresh") is None
