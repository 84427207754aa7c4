"""DAgger (the distilled variant): imitation on a tiny task, a frozen teacher, beta, teacher checks, the CLI."""

from __future__ import annotations

import json

import pytest
import torch
import yaml
from conftest import assert_clean_error, call
from conftest import TINY
from tiny_env import PointMassEnv
from torchrl.data import Unbounded

from blinddex.algos.dagger import DAgger
from blinddex.algos.teacher import load_teacher
from blinddex.algos.ppo import make_networks
from blinddex.errors import CheckpointError, ConfigError
from blinddex.checkpoint import Checkpoint

DAGGER = dict(lr=3e-3, num_epochs=5, num_minibatches=4, max_grad_norm=1.0, beta_start=1.0, beta_decay_iterations=4)


class TeacherPointMass(PointMassEnv):
    """The point mass with a `teacher_policy` key (the student's input plus a constant): a teacher that is any
    function of it is one the student can imitate exactly."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.observation_spec["teacher_policy"] = Unbounded((self.n, 3))

    def _obs(self):
        out = super()._obs()
        out["teacher_policy"] = torch.cat([out["policy"], torch.ones(self.n, 1)], -1)
        return out


def test_student_imitation_error_falls_and_the_teacher_never_changes():
    from torchrl.collectors import Collector

    torch.manual_seed(0)
    env = TeacherPointMass(num_envs=32, episode_steps=40, seed=0)
    student = make_networks(2, 2, 1, TINY)
    teacher = make_networks(3, 3, 1, TINY)  # a random (fixed) deterministic policy
    before = {k: v.clone() for k, v in teacher.actor.state_dict().items()}
    dagger = DAgger(student, teacher, DAGGER, iterations=12, generator=torch.Generator().manual_seed(1))
    dagger.begin_iteration(1)
    collector = Collector(env, dagger.policy, frames_per_batch=32 * 40, total_frames=32 * 40 * 12,
                          auto_register_policy_transforms=False)
    errs, betas = [], []
    gen = torch.Generator().manual_seed(2)
    for it, batch in enumerate(collector, start=1):
        stats = dagger.update(batch, generator=gen)
        errs.append(stats["dagger/action_err"])
        betas.append(stats["dagger/beta"])
        dagger.begin_iteration(it + 1)
    collector.shutdown()
    assert betas[:5] == pytest.approx([1.0, 0.75, 0.5, 0.25, 0.0]) and betas[-1] == 0.0
    assert errs[-1] < 0.1 * errs[0], errs  # the acting student's error to its labels falls
    for k, v in teacher.actor.state_dict().items():
        assert torch.equal(v, before[k]), k  # the teacher (weights and normalizer) never changes
    assert all(not p.requires_grad for p in teacher.actor.parameters())


def test_mixture_executes_the_teacher_with_probability_beta():
    from tensordict import TensorDict

    student, teacher = make_networks(2, 2, 1, TINY), make_networks(3, 3, 1, TINY)
    dagger = DAgger(student, teacher, DAGGER, iterations=10, generator=torch.Generator().manual_seed(0))
    td = TensorDict({"policy": torch.randn(4000, 2), "teacher_policy": torch.randn(4000, 3)}, [4000])
    for beta in (0.0, 0.3, 1.0):
        dagger.policy.module.beta = beta
        out = dagger.policy(td.clone())
        from_teacher = (out["action"] == out["teacher_action"]).all(-1)
        assert from_teacher.float().mean().item() == pytest.approx(beta, abs=0.03)
        assert torch.equal(out["action"][~from_teacher], out["student_action"][~from_teacher])


def _fake_run(root, task, variant, robot="g1", dims=None):
    run_dir = root / task / variant / "seed0"
    run_dir.mkdir(parents=True)
    (run_dir / "config.yaml").write_text(yaml.safe_dump({"task": {"name": task}, "variant": {"name": variant}}))
    Checkpoint(iteration=1, frames=0, task=task, variant=variant, robot=robot, learner="ppo", dims=dims or {},
               policy_layout={}, learner_state={}, estimator_state={}, rng={}).save(run_dir / "checkpoint.pt")
    return run_dir


def _distilled_cfg(root, teacher=None):
    return {"task": {"name": "football"}, "variant": {"name": "distilled", "teacher_variant": "privileged"},
            "robot": {"name": "g1"}, "runs_root": str(root), "seed": 0, "teacher": teacher}


def test_missing_or_foreign_teachers_are_rejected(tmp_path):
    with pytest.raises(ConfigError, match="no teacher checkpoint at .*train it first"):
        load_teacher(_distilled_cfg(tmp_path))
    walking = _fake_run(tmp_path, "locomotion", "privileged")
    with pytest.raises(CheckpointError, match="locomotion/privileged/g1, not football/privileged/g1"):
        load_teacher(_distilled_cfg(tmp_path, teacher=str(walking)))
    blind = _fake_run(tmp_path, "football", "blind_nose")
    with pytest.raises(CheckpointError, match="football/blind_nose/g1"):
        load_teacher(_distilled_cfg(tmp_path, teacher=str(blind / "checkpoint.pt")))
    ok = _fake_run(tmp_path, "football", "privileged")
    assert load_teacher(_distilled_cfg(tmp_path))[2] == ok / "checkpoint.pt"  # found by default
    own = {**_distilled_cfg(tmp_path), "variant": {"name": "privileged"}, "run_dir": str(ok)}  # kickstarting itself
    with pytest.raises(ConfigError, match="this run's own checkpoint"):
        load_teacher(own, who="algo.kickstart learns from a teacher")


def test_distilled_finds_its_teacher_trains_and_evaluates(smoke_runs, tmp_path):
    run_dir = smoke_runs("football", "distilled")  # its teacher: the shared privileged run beside it
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert all("dagger/loss" in r and "dagger/action_err" in r and "estimator/err" in r for r in rows)
    assert rows[0]["dagger/beta"] == 1.0 and rows[1]["dagger/beta"] == pytest.approx(0.98)
    ckpt = Checkpoint.load(run_dir / "checkpoint.pt")
    assert ckpt.learner == "dagger" and ckpt.teacher.endswith("privileged/seed0/checkpoint.pt")
    ev = json.loads((run_dir / "eval.json").read_text())
    assert ev["variant"] == "distilled" and ev["episodes"] == 8 and "success_pct" in ev["metrics"]
    proc = call("blinddex.evaluate", f"run={run_dir}", "episodes=3", f"out={tmp_path / 'again.json'}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads((tmp_path / "again.json").read_text())["episodes"] == 3


def test_teacher_input_follows_the_teachers_config_and_a_mismatched_layout_is_rejected(tmp_path):
    # a privileged teacher trained with another history length: the env builds its input from its own config
    proc = call("blinddex.train", "task=football", "variant=privileged", "variant.history=3", "scale=smoke",
                "logger=none", "train.iterations=1", "eval.enabled=false", f"runs_root={tmp_path}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    teacher = tmp_path / "football" / "privileged" / "seed0"
    proc = call("blinddex.train", "task=football", "variant=distilled", "scale=smoke", "logger=none",
                "train.iterations=1", "eval.enabled=false", f"runs_root={tmp_path}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    # a checkpoint whose saved layout disagrees with what its config builds (e.g. a term changed size since)
    ckpt = Checkpoint.load(teacher / "checkpoint.pt")
    ckpt.dims["policy"] += 1
    ckpt.save(teacher / "checkpoint.pt")
    out = tmp_path / "other"
    proc = call("blinddex.train", "task=football", "variant=distilled", "scale=smoke", "logger=none",
                f"teacher={teacher}", f"runs_root={out}", cwd=tmp_path)
    assert_clean_error(proc, "does not match", "teacher")
    run_dir = out / "football" / "distilled" / "seed0"  # Hydra may create the directory, nothing is written in it
    assert not run_dir.exists() or not any(run_dir.iterdir())


def test_kickstarted_ppo_trains_beside_its_teacher_and_refuses_a_plus_se_one(smoke_runs, tmp_path):
    """algo.kickstart on a blind run: the teacher (a privileged run) is found by default under runs_root, its input
    emitted beside the student's, the term logged and the teacher recorded; a DAgger student serves as a teacher
    too; a resume with another teacher, a +SE teacher and a coefficient of 0 are one clear error each, before
    anything is written."""
    teacher = smoke_runs("football", "privileged")
    kick = "algo.kickstart={coef: 1.0, ramp_iterations: [2, 3]}"
    proc = call("blinddex.train", "task=football", "variant=blind_nose", "scale=smoke", "logger=none",
                "train.iterations=2", "eval.enabled=false", f"runs_root={teacher.parents[2]}", f"run_dir={tmp_path / 'kick'}",
                kick, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = [json.loads(line) for line in (tmp_path / "kick" / "metrics.jsonl").read_text().splitlines()]
    assert [r["kickstart/coef"] for r in rows] == [1.0, 0.5] and all(r["kickstart/loss"] > 0 for r in rows)
    assert Checkpoint.load(tmp_path / "kick" / "checkpoint.pt").teacher == str((teacher / "checkpoint.pt").resolve())
    student = smoke_runs("football", "distilled")  # a DAgger checkpoint: an actor and no critic
    proc = call("blinddex.train", "task=football", "variant=blind_nose", "scale=smoke", "logger=none",
                "train.iterations=1", "eval.enabled=false", f"teacher={student}", f"run_dir={tmp_path / 'from_student'}",
                kick, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    # resuming the first run with the student as its teacher: refused, the run as it was
    before = (tmp_path / "kick" / "checkpoint.pt").read_bytes()
    proc = call("blinddex.train", "task=football", "variant=blind_nose", "scale=smoke", "logger=none",
                "train.iterations=3", "eval.enabled=false", f"teacher={student}", f"run_dir={tmp_path / 'kick'}",
                kick, cwd=tmp_path)
    assert_clean_error(proc, "learned from the teacher", "fork_from")
    assert (tmp_path / "kick" / "checkpoint.pt").read_bytes() == before
    plus_se = tmp_path / "football" / "blind_se" / "seed0"
    plus_se.mkdir(parents=True)
    (plus_se / "config.yaml").write_text(yaml.safe_dump({"task": {"name": "football"},
                                                         "variant": {"name": "blind_se", "se_feedback": True}}))
    Checkpoint(iteration=1, frames=0, task="football", variant="blind_se", robot="g1", learner="ppo", dims={},
               policy_layout={}, learner_state={}, estimator_state={}, rng={}).save(plus_se / "checkpoint.pt")
    proc = call("blinddex.train", "task=football", "variant=blind_nose", "scale=smoke", "logger=none",
                f"teacher={plus_se}", f"run_dir={tmp_path / 'refused'}", kick, cwd=tmp_path)
    assert_clean_error(proc, "+SE policy", "state-estimate feedback")
    assert not (tmp_path / "refused").exists() or not any((tmp_path / "refused").iterdir())
    proc = call("blinddex.train", "task=football", "variant=blind_nose", "scale=smoke", "logger=none",
                f"teacher={teacher}", f"run_dir={tmp_path / 'zero'}", "algo.kickstart={coef: 0, ramp_iterations: [2, 3]}",
                cwd=tmp_path)
    assert_clean_error(proc, "algo.kickstart.coef", "null switches the term off")
