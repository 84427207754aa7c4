"""The project's shape: task discovery, no import cycles, declared terms, observation groups, typed configs,
Hydra's output directories."""

from __future__ import annotations

import importlib
import json
import shutil
import subprocess
import sys

import pytest
import torch
from conftest import REPO, assert_clean_error, call, compose_train

from blinddex import config
from blinddex.errors import ConfigError


def test_the_registry_finds_every_task_module_by_itself():
    from blinddex.envs import tasks
    from blinddex.envs.registry import all_tasks

    root = REPO / "src" / "blinddex" / "envs" / "tasks"
    packages = sorted(p.name for p in root.iterdir() if (p / "__init__.py").is_file())
    assert not [p.name for p in root.glob("*.py") if p.name != "__init__.py"], "a task is a package, not a module"
    found = all_tasks()
    assert sorted(found) == packages == ["football", "locomotion", "skateboard", "suitcase"]
    for name, cls in found.items():
        assert cls.__module__.startswith(f"{tasks.__name__}.{name}.")
        # the package exports its task class; the scene (an MjSpec edit) lives apart from the terms
        assert getattr(importlib.import_module(f"{tasks.__name__}.{name}"), cls.__name__) is cls
        if "edit_spec" in vars(cls):
            assert (root / name / "scene.py").is_file() and (root / name / "terms.py").is_file()
        assert cls.variants and cls.plot_panels and cls.figure_keys and cls.progress_keys


def test_task_state_allocates_its_fields_and_resets_only_the_resettable_rows():
    """A task's memory: each `per_env` field allocated (num_envs, *shape) with its fill; `reset(ids)` writes the
    fill into rows ids of every field that resets and leaves the other rows and `reset=False` fields alone."""
    import math
    from dataclasses import dataclass

    from blinddex.envs.state import NAN, TaskState, per_env

    @dataclass
    class Memory(TaskState):
        timer: torch.Tensor = per_env()
        first: torch.Tensor = per_env(fill=NAN)
        start: torch.Tensor = per_env(2)
        touching: torch.Tensor = per_env(dtype=torch.bool, fill=True)
        size: torch.Tensor = per_env(3, reset=False)  # drawn by the task's randomization before its reset

    m = Memory.allocate(3)
    assert m.start.shape == (3, 2) and m.size.shape == (3, 3) and m.touching.dtype == torch.bool
    assert m.touching.all() and m.first.isnan().all() and not m.timer.any()
    m.timer += 1.5
    m.first[:] = 0.2
    m.start[:] = torch.tensor([0.3, -0.1])
    m.touching = torch.tensor([False, False, False])  # a term's state may be replaced, not only written into
    m.size[:] = 0.4
    m.reset(torch.tensor([1]))
    assert m.timer.tolist() == [1.5, 0.0, 1.5] and math.isnan(m.first[1]) and m.first[0] == pytest.approx(0.2)
    assert torch.allclose(m.start, torch.tensor([[0.3, -0.1], [0.0, 0.0], [0.3, -0.1]]))
    assert m.touching.tolist() == [False, True, False] and (m.size == 0.4).all()


def test_every_object_tasks_memory_is_typed_state_not_extras():
    """What a task writes at reset or in its step hooks is a field of its `State`: after steps, a reset and more
    steps, `extras` holds the same keys and the same constants as after the first reset (the env's per-step
    `terminated` aside)."""
    from blinddex.envs import make_env
    from blinddex.envs.object_task import ObjectTaskState
    from blinddex.envs.registry import all_tasks

    for name, cls in all_tasks().items():
        assert cls.State is not None, name
        if name != "locomotion":
            assert issubclass(cls.State, ObjectTaskState), name
        env = make_env(compose_train(f"task={name}", "variant=privileged" if name != "locomotion" else "variant=imu_pe"),
                       num_envs=2, seed=0, nthread=1)
        try:
            env.reset()
            before = {k: (v.clone() if isinstance(v, torch.Tensor) else v) for k, v in env.task.extras.items()}
            td = env.reset()
            for _ in range(5):
                td["action"] = torch.full(env.action_spec.shape, 0.3)
                td, _ = env.step_and_maybe_reset(td)
            env.task.reset(torch.tensor([0]))
            after = env.task.extras
            assert sorted(set(after) - {"terminated"}) == sorted(set(before) - {"terminated"}), name
            for k, v in before.items():
                if k != "terminated":
                    same = torch.equal(v, after[k]) if isinstance(v, torch.Tensor) else v == after[k]
                    assert same, f"{name}: extras[{k!r}] changed during an episode: memory belongs in the state"
        finally:
            env.close()


def test_every_module_imports_first_without_an_import_cycle():
    """Each module imported first in a clean interpreter state (a cycle that holds only in one import order
    fails here)."""
    mods = sorted(
        "blinddex." + ".".join(p.relative_to(REPO / "src" / "blinddex").with_suffix("").parts)
        for p in (REPO / "src" / "blinddex").rglob("*.py") if p.name != "__init__.py" and p.name != "__main__.py")
    code = (
        "import importlib, sys\n"
        f"for m in {mods!r}:\n"
        "    for k in [k for k in sys.modules if k.startswith('blinddex')]: del sys.modules[k]\n"
        "    importlib.import_module(m)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_generic_modules_name_no_task():
    for name in ("evaluate.py", "plot.py", "figures.py", "train.py", "runner.py"):
        text = (REPO / "src" / "blinddex" / name).read_text()
        assert "football" not in text and "locomotion" not in text, name


def test_a_reward_or_termination_entry_without_a_term_is_an_error(make_walking_env):
    from blinddex.envs import make_env
    from blinddex.errors import ConfigError

    cfg = compose_train("task=locomotion")
    cfg["task"]["rewards"]["track_lin_vel_xyz"] = {"weight": 1.0}
    with pytest.raises(ConfigError, match="task.rewards has no term called 'track_lin_vel_xyz'"):
        make_env(cfg, num_envs=2, seed=0, nthread=1)
    cfg = compose_train("task=locomotion")
    del cfg["task"]["terminations"]["fall"]
    with pytest.raises(ConfigError, match="needs an entry in task.terminations .*missing: fall"):
        make_env(cfg, num_envs=2, seed=0, nthread=1)


def test_the_command_event_fires_every_10_s(make_walking_env):
    env = make_walking_env(num_envs=2, noise=False, push=False)
    env.reset()
    event = next(e for e in env._events if e.name == "resample_command")
    assert event.remaining.tolist() == [500, 500]  # 10 s at 50 Hz
    before = env.task.state.command.clone()
    for _ in range(499):
        event.tick(env)
    assert torch.equal(env.task.state.command, before)
    event.tick(env)
    assert not torch.equal(env.task.state.command, before) and event.remaining.tolist() == [500, 500]


def test_the_critic_reads_the_actors_history_without_noise_and_the_privileged_state(make_football_env):
    """Object tasks (K = 5): critic = the actor's 5 frames (noise-free) + privileged terms (+ z_hat for +SE)."""
    env = make_football_env("blind_se", num_envs=3, noise=True)
    td = env.reset()
    pol, crit = env.buffers["policy"], env.buffers["critic"]
    assert pol.group.history == crit.group.history == 5
    assert crit.dim == 5 * pol.frame_dim + sum(
        crit.layout[t].stop - crit.layout[t].start for t in crit.group.current_terms) + env.se_dim
    assert set(crit.group.current_terms) == {"object_state", "foot_ball_contact", "base_lin_vel", "base_height",
                                              "feet_contact", "support_foot_drift", "ball_drift"}
    # the newest frame of the critic is the actor's terms without noise
    clean = env.newest_frame("policy")
    lay = env.critic_layout
    start = lay["projected_gravity"].start
    assert torch.equal(td["critic"][:, start : start + pol.frame_dim], clean)
    assert not torch.equal(td["policy"][:, start : start + pol.frame_dim], clean)  # the actor's has noise
    assert torch.equal(td["critic"][:, lay["se_estimate"]], td["policy"][:, env.policy_layout["se_estimate"]])


def test_a_misspelled_key_on_the_command_line_is_one_line(tmp_path):
    proc = call("blinddex.train", "+task.domain_randomization.mass_scal=[0.9,1.1]", "scale=smoke", "logger=none",
                f"runs_root={tmp_path}", cwd=tmp_path)
    assert_clean_error(proc, "mass_scal")
    assert proc.returncode == 2 and not any(tmp_path.iterdir())
    proc = call("blinddex.train", "env.num_envs=abc", "scale=smoke", f"runs_root={tmp_path}", cwd=tmp_path)
    assert_clean_error(proc, "env.num_envs", "abc")
    proc = call("blinddex.train", "env.num_envs=0", "scale=smoke", f"runs_root={tmp_path}", cwd=tmp_path)
    assert_clean_error(proc, "env.num_envs=0", ">= 1")


def test_a_misspelled_key_inside_a_copied_yaml_is_one_line_naming_it(tmp_path, monkeypatch):
    conf = tmp_path / "conf"
    shutil.copytree(config.CONF_DIR, conf)
    text = (conf / "task" / "locomotion.yaml").read_text()
    (conf / "task" / "mywalk.yaml").write_text(text.replace("  mass_scale:", "  mass_scal:"))
    from blinddex.config import overrides

    monkeypatch.setattr(config, "CONF_DIR", conf)
    monkeypatch.setattr(overrides, "CONF_DIR", conf)  # where the command line is composed
    with pytest.raises(ConfigError) as err:
        config.prepare_argv(["task=mywalk", "scale=smoke"], "train")
    line = str(err.value)
    assert "\n" not in line and "task.domain_randomization.mass_scal" in line


def test_sweep_values_are_all_composed_before_hydra_runs():
    jobs = config.job_overrides(["-m", "task=locomotion", "variant=imu_pe,noimu_pe", "seed=0,1,2", "hydra/launcher=x"])
    assert jobs[0] == ["task=locomotion", "variant=imu_pe", "seed=0"]
    assert ["task=locomotion", "variant=noimu_pe", "seed=0"] in jobs and ["task=locomotion", "variant=imu_pe", "seed=2"] in jobs
    assert len(jobs) == 4
    with pytest.raises(ConfigError, match="unknown variant 'nope'"):
        config.prepare_argv(["-m", "variant=imu_pe,nope"], "train")


def test_hydra_run_dir_holds_the_run(tmp_path):
    out = tmp_path / "elsewhere"
    proc = call("blinddex.train", "scale=smoke", "logger=none", "train.iterations=1", "eval.episodes=2",
                f"hydra.run.dir={out}", f"runs_root={tmp_path / 'runs'}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads((out / "eval.json").read_text())["episodes"] == 2
    assert (out / "checkpoint.pt").is_file() and not (tmp_path / "runs").exists()


def test_run_dir_in_a_multirun_is_refused(tmp_path):
    # hydra.sweep.dir as the root of a grid: test_cli's multirun
    proc = call("blinddex.train", "-m", "seed=0,1", f"run_dir={tmp_path / 'x'}", "scale=smoke", cwd=tmp_path)
    assert_clean_error(proc, "run_dir names one run")
    assert not (tmp_path / "x").exists()
