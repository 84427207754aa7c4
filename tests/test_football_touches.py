"""scripts/football_touches.py: the touch-geometry probe of a football policy."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from conftest import compose_train, load_script

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "football_touches.py"


def _script():
    return load_script(SCRIPT)


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    mod = _script()
    for argv, what in (([str(tmp_path)], "no config.yaml"), ([str(tmp_path), "episodes=3"], "episodes"),
                       ([str(tmp_path), "envs=abc"], "envs")):
        with pytest.raises(SystemExit) as exc:
            mod.main(argv)
        err = capsys.readouterr().err.strip().splitlines()
        assert exc.value.code == 2 and len(err) == 1 and err[0].startswith("error: ") and what in err[0]


def test_a_sole_started_over_the_ball_touches_it_from_above_and_standing_never_touches():
    from blinddex.envs import make_env

    cfg = compose_train("task=football", "variant=privileged",
                        "curriculum.start_on_object={share:1.0,ramp_iterations:[100,200]}")
    cfg["task"]["noise"], cfg["task"]["domain_randomization"] = {}, {}
    env = make_env(cfg, num_envs=8, seed=0, nthread=1)
    try:
        def hold(td):  # q_des = the current joint positions: the raised leg's start pose held, then wherever it is
            td.set("action", env.state().q_rel / 0.25)
            return td

        def stand(td):  # q_des = q_default: the standing start, which no spawned ball touches
            td.set("action", torch.zeros(env.num_envs, env.action_spec.shape[-1]))
            return td

        mod = _script()
        env.set_training_iteration(1)  # every reset with the right sole 1-8 cm over a ball under it
        g = mod.touch_geometry(env, hold)
        assert (g["contact_s"] > 0).mean() >= 0.5  # the sole settles onto the ball in most episodes
        assert g["over"].size > 0 and (g["over"] >= 0.05).mean() > 0.9  # from above: sole centre over the ball's
        assert g["horizontal"].max() < 0.11 and g["over"].max() < 0.2  # within a radius of it horizontally
        env.set_training_iteration(None)  # evaluation: the standing start, the ball in the spawn rectangle
        g = mod.touch_geometry(env, stand)
        assert (g["contact_s"] == 0).all() and g["over"].size == g["horizontal"].size == 0
    finally:
        env.close()
