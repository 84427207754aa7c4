"""scripts/suitcase_hold_pose.py: a reach pose held as a constant action on the suitcase task."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import compose_train, load_script

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "suitcase_hold_pose.py"


def _script():
    return load_script(SCRIPT)


def test_bad_input_is_one_line_and_exit_2(capsys):
    mod = _script()
    for argv, what in ((["seconds=-1"], "seconds"), (["envs=abc"], "envs"), (["above=high"], "above"),
                      (["upward"], "upward")):
        with pytest.raises(SystemExit) as exc:
            mod.main(argv)
        err = capsys.readouterr().err.strip().splitlines()
        assert exc.value.code == 2 and len(err) == 1 and err[0].startswith("error: ") and what in err[0]


def test_the_script_sets_the_harness_and_full_terminations_whatever_the_preset_trains_with():
    mod = _script()
    off = compose_train(*mod.train_overrides(False, []))
    on = compose_train(*mod.train_overrides(True, []))
    assert off["curriculum"]["balance_assist"] is None and off["curriculum"]["soft_terminations"] is None
    assert on["curriculum"]["balance_assist"]["tilt_stiffness"] == 300.0 and on["curriculum"]["soft_terminations"] is None


def test_the_pose_over_the_gap_brings_the_hand_to_the_bar_and_standing_does_not():
    from blinddex.envs import make_env
    from blinddex.envs.tasks.suitcase import REACH_JOINTS

    mod = _script()
    cfg = compose_train("task=suitcase", "variant=privileged", "curriculum.spawn_ramp_iterations=[100,300]",
                        mod.HARNESS)
    cfg["task"]["noise"], cfg["task"]["domain_randomization"] = {}, {}
    env = make_env(cfg, num_envs=4, seed=0, nthread=1)
    try:
        env.set_training_iteration(0)  # every case at spawn.first, unrotated
        pose = mod.solved_pose(env, cfg["task"], above=0.15, behind=0.05)
        # the reach needs the waist and the right arm, several action units from q_default, and nothing else
        assert set(pose) <= set(REACH_JOINTS) and abs(pose["right_shoulder_pitch_joint"]) > 1.0
        _, _, raised = mod.hold(env, pose, seconds=0.4)
        _, _, standing = mod.hold(env, {}, seconds=0.4)
    finally:
        env.close()
    assert [r["t"] for r in raised] == pytest.approx([0.2, 0.4])
    # at 0.4 s (measured: 0.057 m, the bar touched in most envs) against the standing hand 0.35 m from the gap
    assert raised[-1]["dist"] < 0.12 < 0.3 < standing[-1]["dist"]
    assert standing[-1]["bar"] == 0.0
