"""Entry points run as a user would: smoke train + evaluate per walking variant and task, the one multirun, and
the bad-input cases of train and evaluate (in this process; one of them in a fresh interpreter)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import WALKING_VARIANTS, assert_clean_error, call, compose_train, run, train_here

@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """The README's command as a user types it, in a fresh interpreter, with the default (wandb offline) logger."""
    root = tmp_path_factory.mktemp("runs")
    proc = run("blinddex.train", "task=locomotion", "variant=imu_pe", "seed=0", "scale=smoke", f"runs_root={root}",
               cwd=root)
    return root / "locomotion" / "imu_pe" / "seed0", proc


@pytest.mark.parametrize("variant", WALKING_VARIANTS)
def test_smoke_train_and_eval(cli_run, smoke_runs, variant):
    """Every walking variant trains and evaluates (the first through the command line, the others in-process)."""
    if variant == WALKING_VARIANTS[0]:
        run_dir, proc = cli_run
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert f"results in {run_dir}" in proc.stdout
        assert "it 2/2" in proc.stdout and "fps" in proc.stdout and "ETA" in proc.stdout
        assert list((run_dir / "wandb").glob("offline-run-*")), "wandb offline files missing"
    else:
        run_dir = smoke_runs("locomotion", variant)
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
    assert "it 2/2" in (run_dir / "train.log").read_text()


def test_evaluate_cli_writes_eval_json(smoke_runs, tmp_path):
    run_dir = smoke_runs("locomotion", "imu_pe")
    out = tmp_path / "eval.json"
    proc = run("blinddex.evaluate", f"run={run_dir}", "episodes=5", f"out={out}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    ev = json.loads(out.read_text())
    assert ev["episodes"] == 5 and set(ev["metrics"]) >= {"survival_pct", "lin_vel_err"}


def test_finished_run_is_skipped_and_force_moves_it_aside(smoke_runs, tmp_path):
    run_dir = smoke_runs.copy(smoke_runs("locomotion", "noimu_pe"), tmp_path / "locomotion" / "noimu_pe" / "seed0")
    before = (run_dir / "eval.json").read_bytes()
    proc = call("blinddex.train", "variant=noimu_pe", "scale=smoke", "logger=none", f"runs_root={tmp_path}",
                cwd=tmp_path)
    assert proc.returncode == 0 and "already finished" in proc.stdout, proc.stderr
    assert (run_dir / "eval.json").read_bytes() == before


def test_unfinished_run_is_not_overwritten(tmp_path):
    run_dir = tmp_path / "locomotion" / "imu_pe" / "seed0"
    run_dir.mkdir(parents=True)
    (run_dir / "metrics.jsonl").write_text('{"iteration": 1}\n')
    proc = call("blinddex.train", "scale=smoke", "logger=none", f"runs_root={tmp_path}", cwd=tmp_path)
    assert_clean_error(proc, "unfinished run", "force=true")
    assert (run_dir / "metrics.jsonl").read_text() == '{"iteration": 1}\n'


def test_unknown_task_lists_valid_ones(tmp_path):
    proc = run("blinddex.train", "task=juggling", "scale=smoke", cwd=tmp_path)  # the real start-up, once
    assert_clean_error(proc, "juggling", "locomotion")
    assert proc.returncode == 2 and not any(tmp_path.iterdir())


def test_unknown_variant_lists_valid_ones(tmp_path):
    proc = call("blinddex.train", "variant=xray", "scale=smoke", cwd=tmp_path)
    assert_clean_error(proc, "xray", "imu_pe", "noimu_nope")


def test_unsupported_variant_for_task(tmp_path):
    proc = call("blinddex.train", "variant=blind_se", "scale=smoke", "logger=none", f"runs_root={tmp_path}",
                cwd=tmp_path)  # an object-task variant: composes, then the walking task rejects it
    assert_clean_error(proc, "does not support variant 'blind_se'", "imu_pe, noimu_pe, noimu_nope")
    assert not any(tmp_path.rglob("*.jsonl"))


def test_missing_robot_asset(tmp_path):
    proc = call("blinddex.train", "scale=smoke", "logger=none", "robot.mjcf=/nonexistent/g1.xml",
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

    src = smoke_runs("locomotion", "noimu_nope")
    run_dir = tmp_path / "run"
    shutil.copytree(src, run_dir, ignore=shutil.ignore_patterns("wandb"))
    (run_dir / "checkpoint.pt").write_bytes(b"not a checkpoint at all")
    before = (run_dir / "eval.json").read_bytes()
    proc = call("blinddex.evaluate", f"run={run_dir}", "episodes=4", cwd=tmp_path)
    assert_clean_error(proc, "corrupt", str(run_dir / "checkpoint.pt"))
    assert (run_dir / "eval.json").read_bytes() == before


def test_train_help_lists_groups(tmp_path):
    proc = call("blinddex.train", "--help", cwd=tmp_path)
    assert proc.returncode == 0
    for group in ("task: football, locomotion", "scale: paper, quick, smoke", "logger: none, wandb_offline, wandb_online"):
        assert group in proc.stdout, proc.stdout
    variants = proc.stdout.split("\nvariant: ")[1].splitlines()[0]
    for v in ("imu_pe", "noimu_pe", "noimu_nope", "privileged", "distilled", "blind_nose", "blind_se"):
        assert v in variants


def test_multirun_sweeps_a_seed_range_into_the_grid_root_and_prints_the_paper_table(tmp_path):
    """The suite's one Hydra multirun (the design's command): a variant list x a seed range (`seed=0-1`), under
    `hydra.sweep.dir` as the root of the grid; every job holds its own results; the table of the grid prints the
    paper's value beside ours with the seed count. (Every task's own metrics: the task tests and the smoke runs.)"""
    import numpy as np

    root = tmp_path / "grid"
    proc = run("blinddex.train", "-m", "task=skateboard", "variant=blind_se,blind_nose", "seed=0-1", "scale=smoke",
               "logger=none", "train.iterations=1", "eval.episodes=2", f"hydra.sweep.dir={root}", cwd=tmp_path,
               timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert not (tmp_path / "runs").exists()  # the grid's root is hydra.sweep.dir, not the default runs_root
    runs = sorted(root.glob("skateboard/*/seed*"))
    assert [str(r.relative_to(root)) for r in runs] == [f"skateboard/{v}/seed{s}" for v in ("blind_nose", "blind_se")
                                                        for s in (0, 1)]
    for run_dir in runs:
        ev = json.loads((run_dir / "eval.json").read_text())
        assert (ev["task"], ev["variant"], ev["seed"], ev["episodes"]) == (
            "skateboard", run_dir.parent.name, int(run_dir.name[4:]), 2)
        m = ev["metrics"]
        assert 0.0 <= m["success_pct"] <= 100.0
        assert all(np.isfinite(m[k]) and m[k] >= 0 for k in ("pose_err", "pos_err_cm", "rot_err_deg")), m
        steps = np.load(run_dir / ev["steps_file"])
        assert {"episode", "t", "since_contact"} <= set(steps.files)
    table = call("blinddex.tables", str(root), "--task", "skateboard", cwd=tmp_path)
    assert table.returncode == 0, table.stderr
    row = next(line for line in table.stdout.splitlines() if line.startswith("| Blind+SE |"))
    assert "| 2 |" in row and "89.7" in row  # two seeds; the paper's value beside ours


def test_plot_writes_learning_curve(smoke_runs, tmp_path):
    out = tmp_path / "curve.png"
    proc = call("blinddex.plot", str(smoke_runs("locomotion", "imu_pe")), "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000


def test_se_feedback_trains_and_evaluates(smoke_runs):
    run_dir = smoke_runs("locomotion", "noimu_pe", "variant.se_feedback=true")
    ev = json.loads((run_dir / "eval.json").read_text())
    assert ev["episodes"] == 8 and ev["metrics"]["estimator_err"] > 0
    assert yaml.safe_load((run_dir / "config.yaml").read_text())["variant"]["se_feedback"] is True


def test_football_smoke_train_evaluate_and_step_record(smoke_runs):
    import numpy as np

    run_dir = smoke_runs("football", "blind_nose")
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


def test_suitcase_trains_evaluates_and_prints_its_paper_table(smoke_runs, tmp_path):
    """Suitcase's variable-stiffness student and its privileged teacher: every metric of the paper's table is
    finite, and `tables` prints the paper's value beside ours."""
    import numpy as np

    for variant in ("privileged", "blind_vs_se"):
        run_dir = smoke_runs.copy(smoke_runs("suitcase", variant), tmp_path / "suitcase" / variant / "seed0")
        ev = json.loads((run_dir / "eval.json").read_text())
        m = ev["metrics"]
        assert ev["task"] == "suitcase" and 0.0 <= m["success_pct"] <= 100.0
        if variant != "privileged":
            assert all(np.isfinite(m[k]) and m[k] >= 0 for k in ("success_pct", "tipping_pct", "se_err",
                                                                  "size_err_cm")), m
            steps = np.load(run_dir / ev["steps_file"])
            assert {"episode", "t", "since_contact"} <= set(steps.files)
    table = call("blinddex.tables", str(tmp_path), "--task", "suitcase", cwd=tmp_path)
    assert table.returncode == 0, table.stderr
    row = next(line for line in table.stdout.splitlines() if line.startswith("| Blind+VS+SE |"))
    assert "| 1 |" in row and "85.1" in row


def test_render_writes_video_and_strip_with_the_estimate(smoke_runs, tmp_path):
    run_dir = smoke_runs("football", "blind_se")
    out = tmp_path / "ep.png"
    proc = run("blinddex.render", "--run", str(run_dir), "--seconds", "0.5", "--frames", "3", "--size", "96",
               "--out", str(out), cwd=tmp_path)
    if "could not render" in proc.stderr and "EGL" in proc.stderr:
        pytest.skip(f"no OpenGL context here: {proc.stderr.strip()}")
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    video = out.with_suffix(".mp4")
    assert video.stat().st_size > 1000 and b"ftyp" in video.read_bytes()[:64]


@pytest.mark.video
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
                        "train.video_every=1", "eval.episodes=2", f"run_dir={tmp_path / 'run'}")
    train_here(cfg)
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

    lines: list[str] = []
    result = evaluate_run(smoke_runs("locomotion", "imu_pe"), episodes=8, seed=3, max_envs=4,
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
