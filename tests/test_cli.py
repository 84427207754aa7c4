"""Entry points run as a user would: smoke train + evaluate per walking variant, and every bad-input case."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO, WALKING_VARIANTS, assert_clean_error, run

@pytest.fixture(scope="module")
def smoke_runs(tmp_path_factory):
    """One smoke-scale train + evaluate per walking variant (the first with the default wandb-offline logger)."""
    root = tmp_path_factory.mktemp("runs")
    procs = {}
    for i, variant in enumerate(WALKING_VARIANTS):
        logger = [] if i == 0 else ["logger=none"]
        procs[variant] = run("blinddex.train", "task=locomotion", f"variant={variant}", "seed=0", "scale=smoke",
                             f"runs_root={root}", *logger, cwd=root)
    return root, procs


@pytest.mark.parametrize("variant", WALKING_VARIANTS)
def test_smoke_train_and_eval(smoke_runs, variant):
    root, procs = smoke_runs
    proc = procs[variant]
    assert proc.returncode == 0, proc.stderr[-3000:]
    run_dir = root / "locomotion" / variant / "seed0"
    assert f"results in {run_dir}" in proc.stdout
    for name in ("config.yaml", "git.txt", "metrics.jsonl", "checkpoint.pt", "eval.json", "train.log"):
        assert (run_dir / name).is_file(), name
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [1, 2]
    for key in ("fps", "mean_reward", "lr", "kl", "loss_objective", "loss_critic", "entropy", "frames"):
        assert key in rows[-1]
    assert rows[-1]["frames"] == 2 * 8 * 8  # iterations x envs x steps per env
    for r in rows:  # the estimator's optimizer runs at PPO's current (adaptive) learning rate
        assert r["estimator/lr"] == r["lr"]
        assert {"estimator/err", "estimator/rmse_projected_gravity", "estimator/rmse_base_lin_vel"} <= set(r)
    ev = json.loads((run_dir / "eval.json").read_text())
    assert ev["task"] == "locomotion" and ev["variant"] == variant and ev["seed"] == 0
    assert ev["episodes"] == 8
    assert 0.0 <= ev["metrics"]["survival_pct"] <= 100.0 and ev["metrics"]["lin_vel_err"] >= 0.0
    assert ev["metrics"]["estimator_err"] > 0.0
    assert "it 2/2" in proc.stdout and "fps" in proc.stdout and "ETA" in proc.stdout
    if variant == WALKING_VARIANTS[0]:
        assert list((run_dir / "wandb").glob("offline-run-*")), "wandb offline files missing"


def test_evaluate_cli_writes_eval_json(smoke_runs, tmp_path):
    root, _ = smoke_runs
    run_dir = root / "locomotion" / "imu_pe" / "seed0"
    out = tmp_path / "eval.json"
    proc = run("blinddex.evaluate", f"run={run_dir}", "episodes=5", f"out={out}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    ev = json.loads(out.read_text())
    assert ev["episodes"] == 5 and set(ev["metrics"]) >= {"survival_pct", "lin_vel_err"}


def test_finished_run_is_skipped_and_force_moves_it_aside(smoke_runs):
    root, _ = smoke_runs
    run_dir = root / "locomotion" / "noimu_pe" / "seed0"
    before = (run_dir / "eval.json").read_bytes()
    proc = run("blinddex.train", "variant=noimu_pe", "scale=smoke", "logger=none", f"runs_root={root}", cwd=root)
    assert proc.returncode == 0 and "already finished" in proc.stdout
    assert (run_dir / "eval.json").read_bytes() == before


def test_unfinished_run_is_not_overwritten(tmp_path):
    run_dir = tmp_path / "locomotion" / "imu_pe" / "seed0"
    run_dir.mkdir(parents=True)
    (run_dir / "metrics.jsonl").write_text('{"iteration": 1}\n')
    proc = run("blinddex.train", "scale=smoke", "logger=none", f"runs_root={tmp_path}", cwd=tmp_path)
    assert_clean_error(proc, "unfinished run", "force=true")
    assert (run_dir / "metrics.jsonl").read_text() == '{"iteration": 1}\n'


def test_unknown_task_lists_valid_ones(tmp_path):
    proc = run("blinddex.train", "task=juggling", "scale=smoke", cwd=tmp_path)
    assert_clean_error(proc, "juggling", "locomotion")
    assert not any(tmp_path.iterdir())


def test_unknown_variant_lists_valid_ones(tmp_path):
    proc = run("blinddex.train", "variant=xray", "scale=smoke", cwd=tmp_path)
    assert_clean_error(proc, "xray", "imu_pe", "noimu_nope")


def test_unsupported_variant_for_task(tmp_path):
    proc = run("blinddex.train", "variant=blind_se", "scale=smoke", "logger=none", f"runs_root={tmp_path}",
               cwd=tmp_path)  # an object-task variant: composes, then the walking task rejects it
    assert_clean_error(proc, "does not support variant 'blind_se'", "imu_pe, noimu_pe, noimu_nope")
    assert not any(tmp_path.rglob("*.jsonl"))


def test_missing_robot_asset(tmp_path):
    proc = run("blinddex.train", "scale=smoke", "logger=none", "robot.mjcf=/nonexistent/g1.xml",
               f"runs_root={tmp_path}", cwd=tmp_path)
    assert_clean_error(proc, "robot MJCF not found", "/nonexistent/g1.xml")


def test_missing_mjlab_says_how_to_install(monkeypatch):
    import importlib.util

    from blinddex.robot import AssetError, locate_g1_mjcf

    monkeypatch.setattr(importlib.util, "find_spec", lambda name: None)
    with pytest.raises(AssetError, match=r"pip install --no-deps mjlab==1\.6\.0"):
        locate_g1_mjcf(None)


def test_corrupt_checkpoint_is_named_and_nothing_overwritten(smoke_runs, tmp_path):
    import shutil

    root, _ = smoke_runs
    src = root / "locomotion" / "noimu_nope" / "seed0"
    run_dir = tmp_path / "run"
    shutil.copytree(src, run_dir, ignore=shutil.ignore_patterns("wandb"))
    (run_dir / "checkpoint.pt").write_bytes(b"not a checkpoint at all")
    before = (run_dir / "eval.json").read_bytes()
    proc = run("blinddex.evaluate", f"run={run_dir}", "episodes=4", cwd=tmp_path)
    assert_clean_error(proc, "corrupt", str(run_dir / "checkpoint.pt"))
    assert (run_dir / "eval.json").read_bytes() == before


def test_train_help_lists_groups(tmp_path):
    proc = run("blinddex.train", "--help", cwd=tmp_path)
    assert proc.returncode == 0
    for group in ("task: football, locomotion", "scale: paper, quick, smoke", "logger: none, wandb_offline, wandb_online"):
        assert group in proc.stdout, proc.stdout
    variants = proc.stdout.split("\nvariant: ")[1].splitlines()[0]
    for v in ("imu_pe", "noimu_pe", "noimu_nope", "privileged", "distilled", "blind_nose", "blind_se"):
        assert v in variants


def test_multirun_each_job_holds_its_results(tmp_path):
    proc = run("blinddex.train", "-m", "variant=imu_pe,noimu_nope", "seed=3", "scale=smoke", "logger=none",
               "eval.episodes=2", f"runs_root={tmp_path}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for variant in ("imu_pe", "noimu_nope"):
        ev = json.loads((tmp_path / "locomotion" / variant / "seed3" / "eval.json").read_text())
        assert ev["variant"] == variant and ev["seed"] == 3 and ev["episodes"] == 2


def test_plot_writes_learning_curve(smoke_runs, tmp_path):
    root, _ = smoke_runs
    out = tmp_path / "curve.png"
    proc = run("blinddex.plot", str(root / "locomotion" / "imu_pe" / "seed0"), "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000


def test_se_feedback_trains_and_evaluates(tmp_path):
    proc = run("blinddex.train", "variant=noimu_pe", "variant.se_feedback=true", "scale=smoke", "logger=none",
               "eval.episodes=3", f"runs_root={tmp_path}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ev = json.loads((tmp_path / "locomotion" / "noimu_pe" / "seed0" / "eval.json").read_text())
    assert ev["episodes"] == 3 and ev["metrics"]["estimator_err"] > 0


def test_football_smoke_train_evaluate_and_step_record(tmp_path):
    import numpy as np

    proc = run("blinddex.train", "task=football", "variant=blind_nose", "seed=0", "scale=smoke", "logger=none",
               f"runs_root={tmp_path}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run_dir = tmp_path / "football" / "blind_nose" / "seed0"
    row = json.loads((run_dir / "metrics.jsonl").read_text().splitlines()[-1])
    assert "estimator/rmse_ball_pos_cm" in row and row["estimator/rmse_ball_pos_cm"] > 0
    ev = json.loads((run_dir / "eval.json").read_text())
    m = ev["metrics"]
    assert ev["task"] == "football" and ev["episodes"] == 8
    ended = ev["ended_by_pct"]
    assert set(ended) >= {"fall", "illegal_ball_contact", "diverged"}
    # every ended episode has at least one reason; none is more frequent than the terminations
    assert sum(ended.values()) >= m["termination_pct"] - 1e-2 and max(ended.values()) <= m["termination_pct"] + 1e-2
    assert 0.0 <= m["success_pct"] <= 100.0 and m["loc_err_cm"] > 0 and m["contact_time_s"] >= 0
    assert m["loc_err_cm"] == m["estimator_err_ball_pos_cm"]
    steps = np.load(run_dir / ev["steps_file"])
    assert {"episode", "t", "since_contact", "err_ball_pos_cm"} <= set(steps.files)
    ep, t, since = steps["episode"], steps["t"].astype(float), steps["since_contact"].astype(float)
    assert set(ep.tolist()) == set(range(8))
    # per episode: time advances by one control step; "since contact" is t minus one time of first touch
    for e in range(8):
        te, se = t[ep == e], since[ep == e]
        assert te[0] == 0.0 and np.allclose(np.diff(te), 0.02, atol=2e-3)
        assert np.isnan(se).all() or (not np.isnan(se).any() and np.allclose(te - se, (te - se)[0], atol=5e-3))
    assert abs(float(steps["err_ball_pos_cm"].astype(float).mean()) - m["loc_err_cm"]) < 0.05 * m["loc_err_cm"] + 0.5


def test_render_writes_video_and_strip_with_the_estimate(tmp_path):
    proc = run("blinddex.train", "task=football", "variant=blind_se", "scale=smoke", "logger=none",
               "eval.enabled=false", f"runs_root={tmp_path}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run_dir = tmp_path / "football" / "blind_se" / "seed0"
    out = tmp_path / "ep.png"
    proc = run("blinddex.render", "--run", str(run_dir), "--seconds", "0.5", "--frames", "3", "--size", "96",
               "--out", str(out), cwd=tmp_path)
    if "could not render" in proc.stderr and "EGL" in proc.stderr:
        pytest.skip(f"no OpenGL context here: {proc.stderr.strip()}")
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    video = out.with_suffix(".mp4")
    assert video.stat().st_size > 1000 and b"ftyp" in video.read_bytes()[:64]


@pytest.mark.parametrize("task,variants,seeds,metrics", [
    ("skateboard", "blind_se,blind_nose", "0-1", ("success_pct", "pose_err", "pos_err_cm", "rot_err_deg")),
    ("suitcase", "privileged,blind_vs_se", "0", ("success_pct", "tipping_pct", "se_err", "size_err_cm")),
])
def test_object_task_multirun_trains_evaluates_and_prints_its_paper_table(tmp_path, task, variants, seeds, metrics):
    import numpy as np

    proc = run("blinddex.train", "-m", f"task={task}", f"variant={variants}", f"seed={seeds}", "scale=smoke",
               "logger=none", f"runs_root={tmp_path}", cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = sorted((tmp_path / task).glob("*/seed*"))
    assert len(runs) == len(variants.split(",")) * (2 if seeds == "0-1" else 1)
    for run_dir in runs:
        ev = json.loads((run_dir / "eval.json").read_text())
        m = ev["metrics"]
        assert ev["task"] == task and 0.0 <= m["success_pct"] <= 100.0
        if run_dir.parent.name != "privileged":
            assert all(np.isfinite(m[k]) and m[k] >= 0 for k in metrics), m
            steps = np.load(run_dir / ev["steps_file"])
            assert {"episode", "t", "since_contact"} <= set(steps.files)
    table = run("blinddex.tables", str(tmp_path), "--task", task, cwd=tmp_path)
    assert table.returncode == 0, table.stderr
    label = "Blind+SE" if task == "skateboard" else "Blind+VS+SE"
    row = next(line for line in table.stdout.splitlines() if line.startswith(f"| {label} |"))
    assert "| 2 |" in row or "| 1 |" in row
    assert ("89.7" if task == "skateboard" else "85.1") in row  # the paper's value beside ours


def test_training_renders_rollout_videos_of_its_checkpoints(tmp_path):
    proc = run("blinddex.train", "task=football", "variant=blind_se", "scale=smoke", "logger=none",
               "train.video_every=2", "train.video_seconds=0.5", f"runs_root={tmp_path}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    log_text = (tmp_path / "football" / "blind_se" / "seed0" / "train.log").read_text()
    if "no rollout videos for this run" in log_text and "EGL" in log_text:
        pytest.skip("no OpenGL context here (the run warned once and trained on)")
    videos = tmp_path / "football" / "blind_se" / "seed0" / "videos"
    assert sorted(p.name for p in videos.iterdir()) == ["it00002.mp4", "it00002.png"]
    assert (videos / "it00002.mp4").stat().st_size > 1000


def test_a_failed_rollout_render_is_one_warning_and_training_goes_on(tmp_path, monkeypatch):
    """A machine without OpenGL: the render subprocess fails; training warns once and finishes."""
    from conftest import compose_train

    import blinddex.runner as runner

    calls = []

    real_run = subprocess.run

    def no_gl(cmd, **kw):
        if "blinddex.render" not in cmd:
            return real_run(cmd, **kw)
        calls.append(cmd)
        return subprocess.CompletedProcess(cmd, 2, "", "error: could not render (FatalError: no OpenGL context)\n")

    monkeypatch.setattr(runner.subprocess, "run", no_gl)
    cfg = compose_train("task=football", "variant=blind_nose", "scale=smoke", "logger=none", "train.iterations=3",
                        "train.video_every=1", f"run_dir={tmp_path / 'run'}")
    runner.Runner(cfg).run()
    log_text = (tmp_path / "run" / "train.log").read_text()
    assert log_text.count("warning: no rollout videos for this run (render failed: error: could not render") == 1
    assert len(calls) == 1  # tried once, then off for the run
    assert (tmp_path / "run" / "eval.json").is_file()


def test_evaluation_reports_progress(smoke_runs, tmp_path):
    """Two rounds of 4 envs, 2 s episodes (at most 101 control steps), a line every 10 steps: each names its
    round, a step that is a multiple of 10, the finished episodes (never fewer than the line before, never all: a
    round ends when every env has finished), the env steps/s and an ETA; eval.json is written where asked."""
    import re

    from blinddex.evaluate import evaluate_run

    root, _ = smoke_runs
    lines: list[str] = []
    result = evaluate_run(root / "locomotion" / "imu_pe" / "seed0", episodes=8, seed=3, max_envs=4,
                          out=tmp_path / "eval.json", say=lines.append, progress_every=10)
    assert result["episodes"] == 8 and (tmp_path / "eval.json").is_file()
    pattern = (r"evaluation round (\d)/2 \| step (\d+)/101 \| finished (\d)/4 \| [\d,]+ env steps/s \| "
               r"elapsed \d+m\d\ds \| ETA (\d+)m(\d\d)s")
    parsed = []
    for line in lines:
        m = re.fullmatch(pattern, line)
        assert m, line
        parsed.append(tuple(int(g) for g in m.groups()))
    assert {p[0] for p in parsed} <= {1, 2} and parsed and parsed[0][0] == 1, lines
    for (r0, s0, f0, *_), (r1, s1, f1, *_) in zip(parsed, parsed[1:]):
        assert (r1, s1) > (r0, s0) and (r1 != r0 or f1 >= f0), lines
    assert all(p[1] % 10 == 0 and p[2] < 4 for p in parsed), lines  # a round stops once all 4 have finished
