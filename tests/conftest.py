"""Shared fixtures: composed configs and tiny environments."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from blinddex.config import CONF_DIR

sys.path.insert(0, str(Path(__file__).parent))  # tiny_env

WALKING_VARIANTS = ("imu_pe", "noimu_pe", "noimu_nope")


def compose_train(*overrides: str) -> dict:
    """The train config composed as the CLI would, resolved to plain containers."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="train", overrides=["scale=smoke", "logger=none", *overrides])
    return OmegaConf.to_container(cfg, resolve=True)


def _env_factory(task: str, default_variant: str, default_noise: bool, default_dr: bool):
    """A fixture body: builds small envs of `task` (noise / randomization switchable), closes them after."""
    from blinddex.envs import make_env

    envs = []

    def _make(variant: str = default_variant, num_envs: int = 4, seed: int = 0, noise: bool = default_noise,
              dr: bool = default_dr, **task_overrides):
        cfg = compose_train(f"task={task}", f"variant={variant}")
        if not noise:
            cfg["task"]["noise"] = {}
        if not dr:
            cfg["task"]["domain_randomization"] = {}
        if not task_overrides.pop("push", True):  # walking: push=False switches the push event off
            cfg["task"]["events"]["push"] = None
        cfg["task"].update(task_overrides)
        env = make_env(cfg, num_envs=num_envs, seed=seed, nthread=1)
        envs.append(env)
        return env

    return _make, envs


@pytest.fixture
def make_walking_env():
    """Factory: a small locomotion env; `noise=False`, `dr=False`, `push=False` switch those off."""
    make, envs = _env_factory("locomotion", "imu_pe", True, True)
    yield make
    for env in envs:
        env.close()


@pytest.fixture
def make_football_env():
    """Factory: a small football env, without noise and robot randomization unless asked."""
    make, envs = _env_factory("football", "blind_nose", False, False)
    yield make
    for env in envs:
        env.close()


@pytest.fixture(autouse=True, scope="session")
def _mujoco_log_outside_the_repo(tmp_path_factory):
    """In-process envs that diverge (on purpose) log to a temporary file, not MUJOCO_LOG.TXT in the checkout."""
    from blinddex.runs import mujoco_log

    with mujoco_log(tmp_path_factory.mktemp("mujoco") / "mujoco.log"):
        yield


# ---------------------------------------------------------------------------- shared helpers
REPO = Path(__file__).resolve().parents[1]


def run(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "WANDB_SILENT": "true", "HYDRA_FULL_ERROR": "0"}
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)


def assert_clean_error(proc: subprocess.CompletedProcess, *fragments: str) -> None:
    """Non-zero exit, no traceback, one line on stderr containing every fragment."""
    assert proc.returncode != 0, proc.stdout
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = [line for line in proc.stderr.strip().splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    for fragment in fragments:
        assert fragment in lines[0], proc.stderr


TINY = dict(
    normalizer_eps=1e-2, actor_hidden=[64, 64], critic_hidden=[64, 64], init_noise_std=1.0, gamma=0.99, lam=0.95,
    clip=0.2, entropy_coef=0.001, value_coef=1.0, lr=3e-4, desired_kl=0.01, schedule="adaptive", num_epochs=5,
    num_minibatches=4, max_grad_norm=1.0,
)


def fake_batch(nets, n=32, seed=0):
    """A fake collected batch [n, 1] with actor outputs, a log-prob and rewards."""
    g = torch.Generator().manual_seed(seed)
    td = TensorDict(
        {"policy": torch.randn(n, 1, 3, generator=g), "critic": torch.randn(n, 1, 4, generator=g)}, batch_size=[n, 1]
    )
    with torch.no_grad():
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        with set_exploration_type(ExplorationType.RANDOM):
            nets.actor(td)
    nxt = TensorDict({
        "policy": torch.randn(n, 1, 3, generator=g), "critic": torch.randn(n, 1, 4, generator=g),
        "reward": torch.randn(n, 1, 1, generator=g), "done": torch.zeros(n, 1, 1, dtype=torch.bool),
        "terminated": torch.zeros(n, 1, 1, dtype=torch.bool),
    }, batch_size=[n, 1])
    td["next"] = nxt
    return td


@pytest.fixture
def make_skateboard_env():
    """Factory: a small skateboard env, without noise and robot randomization unless asked."""
    make, envs = _env_factory("skateboard", "blind_nose", False, False)
    yield make
    for env in envs:
        env.close()


@pytest.fixture
def make_suitcase_env():
    """Factory: a small suitcase env, without noise and robot randomization unless asked."""
    make, envs = _env_factory("suitcase", "blind_nose", False, False)
    yield make
    for env in envs:
        env.close()
