"""scripts/football_touches.py: the touch-geometry probe of a football policy."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import torch

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "football_touches.py"


def _script():
    spec = importlib.util.spec_from_file_location("football_touches", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    mod = _script()
    assert mod.main([str(tmp_path)]) == 2  # no config.yaml there
    assert mod.main([str(tmp_path), "episodes=3"]) == 2  # not one of its keys
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "no config.yaml" in err[0] and "unknown argument episodes=3" in err[1]
    assert all("usage: .venv/bin/python scripts/football_touches.py RUN" in line for line in err)


def test_a_standing_policy_never_touches_and_every_episode_is_counted(make_football_env):
    env = make_football_env(num_envs=4)

    def stand(td):  # q_des = q_default: the standing start, which no spawned ball touches
        td.set("action", torch.zeros(env.num_envs, env.action_spec.shape[-1]))
        return td

    g = _script().touch_geometry(env, stand)
    assert g["contact_s"].shape == (4,) and np.all(g["contact_s"] == 0.0)
    assert g["over"].shape == g["horizontal"].shape == (0,)
