"""Shared fixtures: composed configs and tiny environments."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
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
