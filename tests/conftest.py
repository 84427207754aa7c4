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


@pytest.fixture
def make_walking_env():
    """Factory: a small locomotion env; `noise=False` and `dr=False` switch off noise and randomization."""
    from blinddex.envs import make_env

    envs = []

    def _make(variant: str = "imu_pe", num_envs: int = 4, seed: int = 0, noise: bool = True, dr: bool = True,
              push: bool = True, **task):
        cfg = compose_train(f"variant={variant}")
        if not noise:
            cfg["task"]["noise"] = {}
        if not dr:
            cfg["task"]["domain_randomization"] = {}
        cfg["task"]["push"]["enabled"] = push
        cfg["task"].update(task)
        env = make_env(cfg, num_envs=num_envs, seed=seed, nthread=1)
        envs.append(env)
        return env

    yield _make
    for env in envs:
        env.close()


@pytest.fixture
def make_football_env():
    """Factory: a small football env; `noise=False` and `dr=False` switch off noise and robot randomization."""
    from blinddex.envs import make_env

    envs = []

    def _make(variant: str = "blind_nose", num_envs: int = 4, seed: int = 0, noise: bool = False, dr: bool = False,
              **task):
        cfg = compose_train("task=football", f"variant={variant}")
        if not noise:
            cfg["task"]["noise"] = {}
        if not dr:
            cfg["task"]["domain_randomization"] = {}
        cfg["task"].update(task)
        env = make_env(cfg, num_envs=num_envs, seed=seed, nthread=1)
        envs.append(env)
        return env

    yield _make
    for env in envs:
        env.close()
