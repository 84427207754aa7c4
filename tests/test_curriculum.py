"""Event curricula (`curriculum.push_ramp_iterations`): training ramps the pushes in; evaluation never does."""

from __future__ import annotations

import pytest
import torch
from conftest import compose_train

from blinddex.envs import mdp
from blinddex.envs.events import IntervalEvent
from blinddex.errors import ConfigError


def test_ramp_is_off_then_linear_then_full_and_full_outside_training():
    ev = IntervalEvent("push", mdp.event_push, [1.0, 1.0], {"max_vel_xy": 0.5, "ramp_iterations": [100, 300]},
                        n=2, dt=0.02)
    got = {}
    for it in (1, 99, 100, 200, 299, 300, 5000, None):
        ev.set_iteration(it)
        got[it] = ev.scale
    assert got[1] == got[99] == 0.0
    assert got[100] == pytest.approx(1 / 201) and got[200] == pytest.approx(101 / 201)  # linear in the iteration
    assert got[299] == pytest.approx(200 / 201) and got[300] == got[5000] == 1.0
    assert got[None] == 1.0  # evaluation and rendering set no iteration: the task as the paper evaluates it
    assert ev.params == {"max_vel_xy": 0.5} and ev.takes_scale


def test_malformed_ramp_is_one_clear_error():
    for bad in ([300, 100], [5], [-1, 3], 5, "abc"):
        with pytest.raises(ConfigError, match="events.push.ramp_iterations must be"):
            IntervalEvent("push", mdp.event_push, [1.0, 1.0], {"max_vel_xy": 0.5, "ramp_iterations": bad}, 2, 0.02)


def test_push_strength_scales_the_kick_and_an_off_event_only_rearms(make_walking_env):
    env = make_walking_env(num_envs=4, noise=False, dr=False)
    env.reset()
    ids = torch.arange(4)
    v = env.root.qvel_adr
    kicks = {}
    for scale in (1.0, 0.25):
        before = env._qvel[:, v : v + 2].clone()
        state = env.generator.get_state()
        mdp.event_push(env, ids, max_vel_xy=0.5, scale=scale)
        kicks[scale] = env._qvel[:, v : v + 2] - before
        env.generator.set_state(state)  # the same draws for the second scale
    assert kicks[1.0].abs().max() > 0.05 and kicks[1.0].abs().max() <= 0.5
    assert torch.allclose(kicks[0.25], 0.25 * kicks[1.0])

    push = next(e for e in env._events if e.name == "push")
    push.ramp = (10, 20)
    env.set_training_iteration(1)  # before the ramp: due pushes are skipped, their countdowns re-armed
    assert env.curriculum() == {"curriculum/push": 0.0}
    push.remaining[:] = 1
    calls = []
    push.fn = lambda *a, **k: calls.append(k)
    push.tick(env)
    assert calls == [] and bool((push.remaining >= 1).all())
    env.set_training_iteration(15)
    push.remaining[:] = 1
    push.tick(env)
    assert calls and calls[0]["scale"] == pytest.approx(6 / 11)


def test_the_workstation_preset_ramps_walking_pushes_and_the_paper_scale_does_not():
    ws = compose_train("task=locomotion", "scale=workstation")
    assert ws["task"]["events"]["push"]["ramp_iterations"] == [100, 300]
    assert (ws["algo"]["schedule"], ws["algo"]["lr"], ws["algo"]["init_noise_std"]) == ("adaptive", 3e-4, 0.5)
    assert (ws["algo"]["adaptive_from"], ws["algo"]["min_lr"]) == (800, 1e-4)  # fixed 3e-4 until standing
    paper = compose_train("task=locomotion", "scale=paper")
    assert paper["task"]["events"]["push"]["ramp_iterations"] is None
    assert (paper["algo"]["schedule"], paper["algo"]["init_noise_std"]) == ("adaptive", 1.0)  # the paper's PPO
    assert (paper["algo"]["adaptive_from"], paper["algo"]["min_lr"]) == (1, 1e-5)


def test_a_scale_specializes_one_task_and_the_command_line_still_wins():
    # conf/scale_task/workstation_locomotion.yaml: linear tracking 2.0 for walking at the workstation preset only
    weight = lambda *o: compose_train(*o)["task"]["rewards"]["track_lin_vel_xy"]["weight"]  # noqa: E731
    assert weight("task=locomotion", "scale=workstation") == 2.0
    assert weight("task=locomotion", "scale=paper") == weight("task=locomotion", "scale=quick") == 1.0
    assert weight("task=locomotion", "scale=workstation", "task.rewards.track_lin_vel_xy.weight=1.5") == 1.5
    football = compose_train("task=football", "scale=workstation")
    ws_walk = compose_train("task=locomotion", "scale=workstation")
    rewards = football["task"]["rewards"]
    assert "track_lin_vel_xy" not in rewards and rewards["foot_above_ball"]["weight"] == 5.0
    # conf/scale_task/workstation_football.yaml: probe R22's training recipe, this preset only
    assert rewards["alive"]["weight"] == 1.0 and football["algo"]["critic_warmup_iterations"] == 0
    assert football["algo"]["adaptive_from"] == 601 and football["algo"]["init_action_mean"]["right_knee_joint"] == 5.6
    assert rewards["foot_ball_approach"] == {"weight": 10.0, "std": 0.3}
    cur = football["curriculum"]
    assert cur["balance_assist"]["ramp_iterations"] == [250, 500] and cur["object_damping"]["start_value"] == 50.0
    assert set(cur["soft_terminations"]) == {"support_foot_motion", "ball_displacement", "illegal_ball_contact"}
    paper = compose_train("task=football", "scale=paper")
    assert paper["task"]["rewards"]["alive"]["weight"] == 5.0 and paper["algo"]["init_action_mean"] is None
    assert paper["task"]["rewards"]["foot_ball_approach"] is None and paper["curriculum"]["balance_assist"] is None
    # the walking preset keeps the scale's KL rule from 800 and no initial mean
    assert ws_walk["algo"]["adaptive_from"] == 800 and ws_walk["algo"]["init_action_mean"] is None


def test_the_workstation_suitcase_preset_is_probe_s8s_recipe_and_the_paper_scale_is_not():
    # conf/scale_task/workstation_suitcase.yaml: S8's training keys (docs/suitcase.md), this preset only
    ws = compose_train("task=suitcase", "scale=workstation")
    assert (ws["algo"]["adaptive_from"], ws["algo"]["min_lr"]) == (301, 1e-5)
    assert ws["algo"]["init_action_mean"]["right_shoulder_pitch_joint"] == -2.25
    assert ws["task"]["rewards"]["alive"]["weight"] == 1.0
    cur = ws["curriculum"]
    assert cur["spawn_ramp_iterations"] == [100, 300] and cur["balance_assist"]["ramp_iterations"] == [250, 500]
    assert cur["soft_terminations"] == {"illegal_case_contact": {"penalty": -0.005, "until_iteration": 300}}
    assert ws["task"]["case"]["spawn"]["ramp_iterations"] == [100, 300]  # the task reads the curriculum's ramp
    paper = compose_train("task=suitcase", "scale=paper")
    assert paper["task"]["rewards"]["alive"]["weight"] == 5.0 and paper["algo"]["init_action_mean"] is None
    assert paper["curriculum"]["balance_assist"] is None and paper["curriculum"]["soft_terminations"] is None


def _football_env(*overrides: str, num_envs: int = 64):
    from blinddex.envs import make_env

    cfg = compose_train("task=football", "variant=privileged", *overrides)
    cfg["task"]["noise"], cfg["task"]["domain_randomization"] = {}, {}
    return make_env(cfg, num_envs=num_envs, seed=0, nthread=1)


def test_football_spawn_curriculum_grows_the_rectangle_from_its_first_point():
    env = _football_env("curriculum.spawn_ramp_iterations=[10,20]")
    try:
        spawn = env.task_cfg["ball"]["spawn"]
        assert spawn["ramp_iterations"] == [10, 20] and spawn["first"] == [0.27, -0.12]
        (x0, x1), (y0, y1) = spawn["x"], spawn["y"]

        def placed(iteration):
            env.set_training_iteration(iteration)
            env.reset()
            return env.task.state.ball_spawn_xy.double()

        xy = placed(1)  # before the ramp: every ball at the first point
        assert env.curriculum() == {"curriculum/ball_spawn": 0.0}
        assert torch.allclose(xy, torch.tensor([0.27, -0.12], dtype=torch.float64).expand_as(xy), atol=1e-6)

        xy = placed(15)  # 6/11 of the way: the rectangle scaled by 6/11 toward (0.27, -0.12)
        c = 6 / 11
        assert env.curriculum()["curriculum/ball_spawn"] == pytest.approx(c)
        lo = torch.tensor([0.27 + c * (x0 - 0.27), -0.12 + c * (y0 + 0.12)], dtype=torch.float64)
        hi = torch.tensor([0.27 + c * (x1 - 0.27), -0.12 + c * (y1 + 0.12)], dtype=torch.float64)
        assert bool(((xy >= lo - 1e-6) & (xy <= hi + 1e-6)).all())
        assert (xy.max(0).values - xy.min(0).values > 0.6 * (hi - lo)).all()  # spread over it, not a point

        for it in (20, None):  # at `full`, and outside training (evaluation): the paper's full rectangle
            xy = placed(it)
            assert bool(((xy[:, 0] >= x0 - 1e-6) & (xy[:, 0] <= x1 + 1e-6)).all())
            assert bool(((xy[:, 1] >= y0 - 1e-6) & (xy[:, 1] <= y1 + 1e-6)).all())
            assert (xy[:, 0] > 0.27 + c * (x1 - 0.27)).any() and (xy[:, 1] < -0.12 + c * (y0 + 0.12)).any()
    finally:
        env.close()


def test_football_spawn_curriculum_is_off_by_default_and_checks_its_point():
    env = _football_env(num_envs=2)
    try:
        env.set_training_iteration(1)
        assert env.task_cfg["ball"]["spawn"]["ramp_iterations"] is None and env.curriculum() == {}
        assert env.task.spawn_bounds() == ((0.27, 0.57), (-0.32, 0.08))
    finally:
        env.close()
    with pytest.raises(ConfigError, match="task.ball.spawn.first must be an"):
        _football_env("curriculum.spawn_ramp_iterations=[10,20]", "task.ball.spawn.first=[0.1,-0.12]", num_envs=2)
    with pytest.raises(ConfigError, match="task.ball.spawn.ramp_iterations must be"):
        _football_env("curriculum.spawn_ramp_iterations=[20,10]", num_envs=2)


def test_football_reverse_curriculum_starts_a_share_with_the_foot_raised_over_the_ball():
    from blinddex.envs.tasks.football.terms import ball_pos_w, kick_foot_point

    env = _football_env("curriculum.start_on_object={share:0.5,ramp_iterations:[10,20]}")
    try:
        names = env.robot.joint_names
        leg = [names.index(f"right_{j}_joint") for j in ("hip_pitch", "knee", "ankle_pitch")]
        r = float(env.task_cfg["ball"]["radius"])

        def started(iteration):
            env.set_training_iteration(iteration)
            env.reset()
            s = env.state()
            return s, kick_foot_point(s)[:, 2] > 0.15  # the raised rows: the sole well off the floor

        s, raised = started(1)  # before the ramp: the full share
        assert env.curriculum() == {"curriculum/start_on_foot": 0.5}
        assert 20 <= int(raised.sum()) <= 44  # ~32 of 64
        sole, ball = kick_foot_point(s), ball_pos_w(s)
        # the ball rests on the floor right under the sole centre, which hovers above its top (never inside it)
        assert torch.allclose(ball[:, 2], torch.full((64,), r), atol=1e-5)
        assert torch.allclose(sole[raised, :2], ball[raised, :2], atol=1e-5)
        gap = sole[raised, 2] - 2 * r  # 1-8 cm over the yaml's ranges
        assert gap.min() > 0.0 and gap.max() < 0.09
        assert torch.allclose(env.task.state.ball_spawn_xy[raised], ball[raised, :2], atol=1e-5)
        # the sole parallel to the floor: the ankle pitch offsets the hip pitch and the knee
        dq = s.q - env.q_default
        assert torch.allclose(dq[raised][:, leg].sum(-1), torch.zeros(int(raised.sum())), atol=1e-5)
        # the PD targets and the previous action hold the raised pose; the other rows target q_default
        ctrl = env._ctrl.float()
        assert torch.allclose(ctrl[raised], s.q[raised], atol=1e-5)
        assert torch.allclose(ctrl[~raised], env.q_default.expand(int((~raised).sum()), -1))
        assert torch.allclose(s.prev_action[raised][:, leg], dq[raised][:, leg] / env.action_scale, atol=1e-4)
        assert bool((s.prev_action[~raised] == 0).all())

        before = int(raised.sum())
        _, raised = started(15)  # 6/11 of the way through the ramp: the share 0.5 (1 - 6/11)
        assert env.curriculum()["curriculum/start_on_foot"] == pytest.approx(0.5 * 5 / 11)
        assert 0 < int(raised.sum()) < before
        for it in (20, None):  # at `full`, and outside training (evaluation): every ball in the rectangle
            _, raised = started(it)
            assert env.curriculum()["curriculum/start_on_foot"] == 0.0 and not raised.any()
    finally:
        env.close()


def test_football_reverse_curriculum_at_share_zero_resets_exactly_as_without_it():
    """Outside its share (evaluation, or past `full`) the curriculum draws nothing: the reset state and the
    generator are bit for bit those of a run without it; a partial reset after a raised one targets q_default."""
    plain = _football_env(num_envs=16)
    on = _football_env("curriculum.start_on_object={share:1.0,ramp_iterations:[2,5]}", num_envs=16)
    try:
        for it in (None, 5, 50):
            plain.set_training_iteration(it), on.set_training_iteration(it)
            plain.reset(), on.reset()
            assert torch.equal(plain._qpos, on._qpos) and torch.equal(plain._ctrl, on._ctrl)
            assert torch.equal(plain.generator.get_state(), on.generator.get_state())
        on.set_training_iteration(1)  # before the ramp, the full share: every row raised
        on.reset()
        assert not torch.equal(on._ctrl[0], on.q_default.double())
        on.set_training_iteration(None)
        on._reset_rows(torch.tensor([0, 1]))  # a partial reset outside training: back to q_default targets
        assert torch.equal(on._ctrl[:2], on.q_default.double().expand(2, -1))
        assert not torch.equal(on._ctrl[2], on.q_default.double())  # the others keep theirs
    finally:
        plain.close(), on.close()


@pytest.mark.parametrize("entry, message", [
    ("0.3", "curriculum.start_on_object must be {share"),
    ("{share:1.5,ramp_iterations:[0,10]}", r"start_on_object.share must be a number in \[0, 1\]"),
    ("{share:0.3,ramp_iterations:[10,0]}", "curriculum.start_on_object.ramp_iterations must be"),
    ("{share:0.3,ramp_iterations:null}", r"ramp_iterations must be \[start, full\], got null"),
    ("{share:true,ramp_iterations:[0,10]}", "curriculum.start_on_object.share must be a number"),
])
def test_football_reverse_curriculum_rejects_a_bad_entry(entry, message):
    with pytest.raises(ConfigError, match=message):
        _football_env(f"curriculum.start_on_object={entry}", num_envs=2)


def test_skateboard_reverse_curriculum_starts_a_share_with_the_right_sole_over_the_deck():
    """`curriculum.start_on_object` on the skateboard: the raised rows' board lies straight with the right sole
    over its axis, `on_deck.sole_from_centre` from its centre, the sole above the deck's top and nothing touching;
    the PD targets hold the pose (the sole comes down onto the deck), the others target q_default; none at the
    ramp's end or in evaluation; a sole place off the deck's flat, or a range that is no [lo, hi], is refused."""
    from blinddex.envs import make_env
    from blinddex.envs.object_task import sole_points
    from blinddex.envs.tasks.skateboard import terms as sk

    cfg = compose_train("task=skateboard", "variant=privileged",
                        "curriculum.start_on_object={share:0.5,ramp_iterations:[10,20]}")
    cfg["task"]["noise"], cfg["task"]["domain_randomization"] = {}, {}
    b = cfg["task"]["board"]
    top = b["wheel_radius"] + b["truck_drop"] + b["thickness"]  # the deck's top over the floor
    env = make_env(cfg, num_envs=64, seed=0, nthread=1)
    try:
        env.set_training_iteration(1)
        td = env.reset()
        s = env.state()
        sole = sole_points(s)[:, 1]
        raised = sole[:, 2] > 0.1
        assert env.curriculum()["curriculum/start_on_deck"] == 0.5 and 20 <= int(raised.sum()) <= 44
        pos, q = sk.board_pos_w(s), sk.board_quat_w(s)
        yaw = torch.rad2deg(2 * torch.atan2(q[:, 3], q[:, 0]))
        assert torch.allclose(yaw[raised], torch.zeros(int(raised.sum())), atol=1e-4)
        along = float(b["on_deck"]["sole_from_centre"])
        torch.testing.assert_close(sole[raised, :2].double(), pos[raised, :2].double() + torch.tensor([along, 0.0],
                                   dtype=torch.float64), rtol=0, atol=1e-5)
        gap = sole[raised, 2] - top
        assert gap.min() > 0.0 and gap.max() < 0.05  # 1-4 cm over the yaml's ranges
        assert not (s.contact_count["board_robot"] > 0).any()  # no start touches the board
        assert torch.allclose(env.task.state.board_spawn_xy[raised], pos[raised, :2].float(), atol=1e-5)
        ctrl = env._ctrl.float()
        assert torch.allclose(ctrl[raised], s.q[raised], atol=1e-5)
        assert torch.allclose(ctrl[~raised], env.q_default.expand(int((~raised).sum()), -1))
        held = env._action.clone()
        for _ in range(10):  # 0.2 s holding the start pose: the raised sole comes down onto the deck
            td["action"] = held.clone()
            td = env.step_mdp(env.step(td))
        on_deck = env.state().contact_count["board_right_ankle_roll_link"] > 0
        assert bool(on_deck[raised].all()) and not on_deck[~raised].any()
        for it in (20, None):
            env.set_training_iteration(it)
            env.reset()
            assert env.curriculum()["curriculum/start_on_deck"] == 0.0
            assert not (sole_points(env.state())[:, 1, 2] > 0.1).any()
    finally:
        env.close()
    with pytest.raises(ConfigError, match=r"task.board.on_deck.sole_from_centre must lie on the deck's flat section"):
        make_env(compose_train("task=skateboard", "variant=privileged", "task.board.on_deck.sole_from_centre=-0.3"),
                 num_envs=2, seed=0, nthread=1)
    with pytest.raises(ConfigError, match=r"task.board.on_deck.knee must be \[lo, hi\] with lo <= hi"):
        make_env(compose_train("task=skateboard", "variant=privileged", "task.board.on_deck.knee=[0.5,0.3]"),
                 num_envs=2, seed=0, nthread=1)
    with pytest.raises(ConfigError, match=r"task.board.on_deck.hip_roll must be \[lo, hi\], got \[0.1\]"):
        make_env(compose_train("task=skateboard", "variant=privileged", "task.board.on_deck.hip_roll=[0.1]"),
                 num_envs=2, seed=0, nthread=1)


def test_skateboard_two_foot_start_stands_both_soles_over_the_deck_and_holds_them_there():
    """`task.board.on_deck.both_feet`: that share of the starts on the deck stand in the split stance: both soles
    flat over the board's axis (left forward), `stride` apart, 1 cm above the deck's top, the board straight under
    their midpoint, nothing touching; held by the PD targets in the harness both feet are on the deck and the
    mount runs (0.5 s held counts 0.5 s); the one-foot starts keep their pose; a share outside [0, 1] and a stance
    the legs cannot reach are refused."""
    from blinddex.envs import make_env
    from blinddex.envs.object_task import sole_points
    from blinddex.envs.tasks.skateboard import terms as sk

    cfg = compose_train("task=skateboard", "variant=privileged",
                        "curriculum.start_on_object={share:1.0,ramp_iterations:[10,20]}", "task.board.on_deck.both_feet=0.5",
                        "curriculum.balance_assist={tilt_stiffness: 300.0, height_stiffness: 3000.0, "
                        "ramp_iterations: [10, 20]}")
    cfg["task"]["noise"], cfg["task"]["domain_randomization"] = {}, {}
    b, c = cfg["task"]["board"], cfg["task"]["board"]["on_deck"]
    top = b["wheel_radius"] + b["truck_drop"] + b["thickness"]
    env = make_env(cfg, num_envs=48, seed=0, nthread=1)
    try:
        env.set_training_iteration(1)
        td = env.reset()
        s = env.state()
        soles = sole_points(s)
        both = soles[:, 0, 2] > 0.1  # the left sole off the floor: the split stance (the one-foot start lifts the right)
        assert 12 <= int(both.sum()) <= 36 and bool((soles[~both, 1, 2] > 0.1).all())
        pos, q = sk.board_pos_w(s), sk.board_quat_w(s)
        yaw = torch.rad2deg(2 * torch.atan2(q[:, 3], q[:, 0]))
        assert torch.allclose(yaw[both], torch.zeros(int(both.sum())), atol=1e-4)
        rel = soles[both] - pos[both, None, :].float()  # board straight: world axes are the board's
        torch.testing.assert_close(rel[:, :, 0], torch.tensor([0.5, -0.5]) * c["stride"] * torch.ones_like(rel[:, :, 0]),
                                   rtol=0, atol=2e-3)
        torch.testing.assert_close(rel[:, 0, 1] - rel[:, 1, 1], torch.full_like(rel[:, 0, 1], 2 * c["half_width"]),
                                   rtol=0, atol=2e-3)
        gap = soles[both, :, 2] - top
        assert gap.min() > 0.005 and gap.max() < 0.015
        feet_quat = s.body_quat[both][:, list(env.task.extras["feet_body"])]  # each sole flat, pointing forward
        assert torch.allclose(feet_quat[..., 0].abs(), torch.ones_like(feet_quat[..., 0]), atol=1e-3)
        assert not (s.contact_count["board_robot"] > 0).any()
        ctrl = env._ctrl.float()
        assert torch.allclose(ctrl[both], s.q[both], atol=1e-5) and torch.allclose(ctrl[~both], s.q[~both], atol=1e-5)
        held = env._action.clone()
        for _ in range(25):
            td["action"] = held.clone()
            td = env.step_mdp(env.step(td))
        st = env.task.state
        assert bool(st.feet_on_deck[both].all()) and not st.feet_on_deck[~both, 0].any()
        assert float(st.mount_time[both].min()) >= 0.4
    finally:
        env.close()
    with pytest.raises(ConfigError, match=r"task.board.on_deck.both_feet must be a share in \[0, 1\], got 1.5"):
        make_env(compose_train("task=skateboard", "variant=privileged", "task.board.on_deck.both_feet=1.5"),
                 num_envs=2, seed=0, nthread=1)
    with pytest.raises(ConfigError, match=r"the legs cannot stand in the split stance stride=1.2"):
        make_env(compose_train("task=skateboard", "variant=privileged", "task.board.on_deck.both_feet=0.5",
                               "task.board.on_deck.stride=1.2"), num_envs=2, seed=0, nthread=1)


def test_a_football_curriculum_on_another_task_is_refused_before_the_run_starts():
    from blinddex.config.schema import validated

    for key, value in (("start_on_object", "{share:0.3,ramp_iterations:[0,10]}"), ("spawn_ramp_iterations", "[0,10]"),
                       ("object_damping", "{start_value:5.0,ramp_iterations:[0,10]}")):
        with pytest.raises(ConfigError,
                           match=f"curriculum.{key}=.* does nothing for task=locomotion: it is football"):
            validated(compose_train("task=locomotion", f"curriculum.{key}={value}"))
    with pytest.raises(ConfigError, match="curriculum.start_on_object.share must be a number"):
        validated(compose_train("task=football", "variant=privileged",
                            "curriculum.start_on_object={share:2,ramp_iterations:[0,10]}"))
    validated(compose_train("task=football", "variant=privileged",
                            "curriculum.start_on_object={share:0.3,ramp_iterations:[0,10]}"))


def test_suitcase_spawn_curriculum_starts_unrotated_at_first_and_grows_to_the_square():
    from blinddex.envs import make_env
    from blinddex.envs.tasks.suitcase import terms as sc

    cfg = compose_train("task=suitcase", "variant=privileged", "curriculum.spawn_ramp_iterations=[10,20]")
    cfg["task"]["noise"], cfg["task"]["domain_randomization"] = {}, {}
    env = make_env(cfg, num_envs=64, seed=0, nthread=1)
    try:
        spawn = env.task_cfg["case"]["spawn"]
        assert spawn["first"] == [0.48, -0.10] and spawn["yaw_deg"] == 45.0

        def placed(iteration):
            env.set_training_iteration(iteration)
            env.reset()
            s = env.state()
            q = sc.case_quat_w(s).double()  # upright: a yaw about z only
            yaw = torch.rad2deg(2 * torch.atan2(q[:, 3], q[:, 0]))
            yaw = (yaw + 180) % 360 - 180
            return sc.case_pos_w(s)[:, :2].double(), yaw

        xy, yaw = placed(1)  # before the ramp: every case at `first`, unrotated
        assert torch.allclose(xy, torch.tensor([0.48, -0.10], dtype=torch.float64), atol=1e-6)
        assert yaw.abs().max() < 1e-3 and env.task.curriculum() == {"case_spawn": 0.0}
        c = 6 / 11  # ramp_scale of iteration 15 in [10, 20] (the ramp counts both ends)
        xy, yaw = placed(15)  # c of the square around `first` (x 0.48-0.68, y -0.15-0.05), yaw within c x 45 deg
        assert xy[:, 0].min() >= 0.48 - 1e-6 and xy[:, 0].max() <= 0.48 + 0.20 * c + 1e-6
        assert xy[:, 1].min() >= -0.10 - 0.05 * c - 1e-6 and xy[:, 1].max() <= -0.10 + 0.15 * c + 1e-6
        assert xy[:, 0].max() > 0.48 + 0.15 * c and xy[:, 1].max() > -0.10 + 0.1 * c  # and it fills it
        assert 0.8 * 45 * c < yaw.abs().max() <= 45 * c + 1e-3
        xy, yaw = placed(None)  # outside training: the paper's square and yaw range
        assert xy[:, 0].max() > 0.6 and xy[:, 1].max() > 0.0 and yaw.abs().max() > 30.0
        assert env.task.curriculum() == {"case_spawn": 1.0}
    finally:
        env.close()
    off = compose_train("task=suitcase", "variant=privileged")
    assert off["curriculum"]["spawn_ramp_iterations"] is None and off["task"]["case"]["spawn"]["ramp_iterations"] is None
    bad = compose_train("task=suitcase", "variant=privileged", "curriculum.spawn_ramp_iterations=[10,20]",
                        "task.case.spawn.first=[0.3,-0.1]")
    with pytest.raises(ConfigError, match=r"task.case.spawn.first must be an \(x, y\) inside the spawn square"):
        make_env(bad, num_envs=2, seed=0, nthread=1)


def test_football_reverse_curriculum_offsets_the_ball_from_the_raised_sole():
    """`ball.on_foot.ball_offset` d: a raised start's ball lies within d of the point under the sole (uniform over
    the disc, so spread over it: mean distance ~2/3 d), inside the full spawn rectangle, touching nothing."""
    from blinddex.envs.tasks.football.terms import ball_pos_w, kick_foot_point

    d = 0.15
    env = _football_env("curriculum.start_on_object={share:1.0,ramp_iterations:[10,20]}",
                        f"task.ball.on_foot.ball_offset={d}", num_envs=256)
    try:
        env.set_training_iteration(1)
        env.reset()
        s = env.state()
        sole, ball = kick_foot_point(s), ball_pos_w(s)
        assert bool((sole[:, 2] > 0.2).all())  # every row raised
        dist = (ball[:, :2] - sole[:, :2]).norm(dim=-1)
        assert float(dist.max()) <= d + 1e-5 and 0.07 < float(dist.mean()) < 0.11
        assert float((dist > 0.1).float().mean()) > 0.3  # not clustered under the sole
        (x0, x1), (y0, y1) = env.task_cfg["ball"]["spawn"]["x"], env.task_cfg["ball"]["spawn"]["y"]
        assert bool(((ball[:, 0] >= x0 - 1e-5) & (ball[:, 0] <= x1 + 1e-5)).all())
        assert bool(((ball[:, 1] >= y0 - 1e-5) & (ball[:, 1] <= y1 + 1e-5)).all())
        assert torch.allclose(env.task.state.ball_spawn_xy, ball[:, :2], atol=1e-5)
        assert not bool((s.contact_count["ball_robot"] > 0).any())  # no part of the robot touches its ball
    finally:
        env.close()
    with pytest.raises(ConfigError, match=r"task.ball.on_foot.ball_offset must be a distance >= 0"):
        _football_env("curriculum.start_on_object={share:1.0,ramp_iterations:[10,20]}",
                      "task.ball.on_foot.ball_offset=-0.1", num_envs=2)
    with pytest.raises(ConfigError, match=r"task.ball.on_foot.ball_offset=0.1 moves the reverse curriculum's ball, "
                                          r"which is off: set curriculum.start_on_object too"):
        _football_env("task.ball.on_foot.ball_offset=0.1", num_envs=2)


def test_skateboard_spawn_curriculum_starts_straight_at_first_and_grows_to_the_rectangle():
    """Skateboard's `curriculum.spawn_ramp_iterations`: every board at `task.board.spawn.first`, yaw 0, before the
    ramp; within the ramp's share of the rectangle and the +-22.5 deg range (and filling it); the paper's outside
    training; without it, the same draws as before it existed (the full region's floats)."""
    from blinddex.envs import make_env
    from blinddex.envs.tasks.skateboard import terms as sk

    cfg = compose_train("task=skateboard", "variant=privileged", "curriculum.spawn_ramp_iterations=[10,20]")
    cfg["task"]["noise"], cfg["task"]["domain_randomization"] = {}, {}
    env = make_env(cfg, num_envs=64, seed=0, nthread=1)
    try:
        spawn = env.task_cfg["board"]["spawn"]
        assert spawn["first"] == [0.6, 0.0] and spawn["yaw_deg"] == 22.5

        def placed(iteration):
            env.set_training_iteration(iteration)
            env.reset()
            s = env.state()
            q = sk.board_quat_w(s).double()  # on its wheels, level: a yaw about z only
            yaw = (torch.rad2deg(2 * torch.atan2(q[:, 3], q[:, 0])) + 180) % 360 - 180
            return sk.board_pos_w(s)[:, :2].double(), yaw

        xy, yaw = placed(1)
        assert torch.allclose(xy, torch.tensor([0.6, 0.0], dtype=torch.float64), atol=1e-5)
        assert yaw.abs().max() < 1e-3 and env.task.curriculum() == {"board_spawn": 0.0}
        c = 6 / 11  # iteration 15 of [10, 20]
        xy, yaw = placed(15)  # x 0.6-0.6+0.2c, y within +-0.25c, yaw within c x 22.5 deg
        assert xy[:, 0].min() >= 0.6 - 1e-5 and xy[:, 0].max() <= 0.6 + 0.2 * c + 1e-5
        assert xy[:, 1].abs().max() <= 0.25 * c + 1e-5 and xy[:, 1].abs().max() > 0.2 * c
        assert 0.8 * 22.5 * c < yaw.abs().max() <= 22.5 * c + 1e-3
        xy, yaw = placed(None)
        assert xy[:, 0].max() > 0.75 and xy[:, 1].abs().max() > 0.2 and yaw.abs().max() > 18.0
        assert env.task.curriculum() == {"board_spawn": 1.0}
    finally:
        env.close()
    # the first resets of seed 0 as the code before the curriculum drew them (8045c46): without it, past the ramp
    # and outside training, the same boards
    before_xy = torch.tensor([[0.73754126, 0.00316688], [0.62293386, 0.06915005], [0.67737973, -0.24558920],
                              [0.76530468, -0.10291845]], dtype=torch.float64)
    before_yaw = torch.tensor([-2.80453957, 4.51243046, 11.10821595, -18.80942270], dtype=torch.float64)
    ramp = "curriculum.spawn_ramp_iterations=[10,20]"
    for overrides, it in (((), None), ((ramp,), 20), ((ramp,), None)):
        env = make_env(compose_train("task=skateboard", "variant=privileged", *overrides), num_envs=4, seed=0,
                       nthread=1)
        try:
            env.set_training_iteration(it)
            env.reset()
            s = env.state()
            q = sk.board_quat_w(s).double()
            assert torch.allclose(sk.board_pos_w(s)[:, :2].double(), before_xy, atol=1e-6)
            assert torch.allclose(torch.rad2deg(2 * torch.atan2(q[:, 3], q[:, 0])), before_yaw, atol=1e-5)
        finally:
            env.close()
    with pytest.raises(ConfigError, match=r"task.board.spawn.first must be an \(x, y\) inside the spawn rectangle"):
        make_env(compose_train("task=skateboard", "variant=privileged", "curriculum.spawn_ramp_iterations=[10,20]",
                               "task.board.spawn.first=[0.5,0.0]"), num_envs=2, seed=0, nthread=1)


def test_football_reverse_curriculum_checks_its_pose_ranges():
    with pytest.raises(ConfigError, match=r"the ankle pitch -\(hip_pitch \+ knee\) offsets .* outside its limits"):
        _football_env("task.ball.on_foot.knee=[0.1,0.8]", num_envs=2)  # the ankle pitch past its 0.524 limit
    with pytest.raises(ConfigError, match=r"task.ball.on_foot.knee must be \[lo, hi\] with lo <= hi"):
        _football_env("task.ball.on_foot.knee=[0.8,0.25]", num_envs=2)


def _rolled(env, speed: float = 1.0, seconds: float = 1.0) -> torch.Tensor:
    """Every env's ball put 1 m ahead of the robot and sent rolling along +x at `speed` (the spin of rolling
    without slipping, about +y); the distance (m) it has gone after `seconds` of physics (the robot's PD targets
    held, far from the ball)."""
    env.reset()
    ball, r = env.task.ball, float(env.task_cfg["ball"]["radius"])
    ball.set_pose(None, pos=torch.tensor([1.0, 0.0, r]), quat=torch.tensor([1.0, 0.0, 0.0, 0.0]))
    ball.set_velocity(None, lin=torch.tensor([speed, 0.0, 0.0]), ang=torch.tensor([0.0, speed / r, 0.0]))
    x0 = env._qpos[:, ball.qpos_adr].clone()
    env.sim.forward()
    env.sim.step(round(seconds / float(env.model.opt.timestep)))
    return env._qpos[:, ball.qpos_adr] - x0


def test_football_slow_ball_damps_the_ball_over_its_ramp_and_never_in_evaluation():
    """`curriculum.object_damping`: the ball's three translational dofs get the damping D = start_value x (1 -
    ramp) at each training reset. A ball sent off at 1 m/s then stops within v m_eff / D (a rolling shell's
    effective mass m (1 + 2/3) ~ 0.72 kg: 0.14 m at D = 5) instead of rolling on for metres; the robot's dofs
    are untouched and evaluation plays the real ball."""
    plain = _football_env(num_envs=4)
    env = _football_env("curriculum.object_damping={start_value:5.0,ramp_iterations:[10,20]}", num_envs=4)
    try:
        assert plain.task._dof_damping is None  # off: the model stays shared, nothing expanded
        a = env.task.ball.qvel_adr
        shared = torch.as_tensor(env.sim.get_model(0).dof_damping).clone()
        env.set_training_iteration(1)
        slow = _rolled(env)
        assert env.curriculum()["curriculum/ball_damping"] == 5.0
        damping = env.task._dof_damping
        assert torch.equal(damping[:, a : a + 3], torch.full((4, 3), 5.0, dtype=damping.dtype))
        robot = [i for i in range(damping.shape[1]) if not a <= i < a + 3]
        assert torch.equal(damping[:, robot], shared[robot].expand(4, -1).to(damping.dtype))
        assert bool((slow > 0.08).all() and (slow < 0.16).all()), slow  # ~v m_eff / D = 0.14 m
        free = _rolled(plain)
        assert bool((free > 0.5).all()), free  # the real ball rolls on (rolling resistance 0.001-0.005 m)
        env.set_training_iteration(15)  # 6/11 of the ramp
        env.reset()
        assert float(damping[0, a]) == pytest.approx(5.0 * 5 / 11)
        for it in (20, None):  # at `full` and outside training: the real ball
            env.set_training_iteration(it)
            assert bool((_rolled(env) > 0.5).all()) and env.curriculum()["curriculum/ball_damping"] == 0.0
            assert bool((damping[:, a : a + 3] == 0.0).all())
    finally:
        plain.close(), env.close()


@pytest.mark.parametrize("entry, message", [
    ("5.0", "curriculum.object_damping must be {start_value"),
    ("{start_value:-1.0,ramp_iterations:[0,10]}", "object_damping.start_value must be a damping > 0"),
    ("{start_value:0.0,ramp_iterations:[0,10]}", "object_damping.start_value must be a damping > 0"),
    ("{start_value:true,ramp_iterations:[0,10]}", "object_damping.start_value must be a damping > 0"),
    ("{start_value:5.0,ramp_iterations:[10,0]}", "curriculum.object_damping.ramp_iterations must be"),
    ("{start_value:5.0,ramp_iterations:null}", r"ramp_iterations must be \[start, full\], got null"),
])
def test_football_slow_ball_rejects_a_bad_entry(entry, message):
    with pytest.raises(ConfigError, match=message):
        _football_env(f"curriculum.object_damping={entry}", num_envs=2)


def _raised_leg_tilts(env, steps: int = 60) -> tuple[torch.Tensor, torch.Tensor]:
    """Every env from the standing start with the right leg raised forward by its PD targets (hip pitch -1.1,
    knee +0.8, ankle pitch +0.3 rad from q_default) and held: (fell within `steps`, max pelvis tilt in degrees
    before the first episode ended). The ball's terminations are off (`_harness_env`): only falls end one."""
    from blinddex.envs import math_utils as mu

    names = env.robot.joint_names
    action = torch.zeros(env.num_envs, env.action_spec.shape[-1])
    for joint, offset in (("hip_pitch", -1.1), ("knee", 0.8), ("ankle_pitch", 0.3)):
        action[:, names.index(f"right_{joint}_joint")] = offset / env.action_scale
    td = env.reset()
    running = torch.ones(env.num_envs, dtype=torch.bool)
    fell, tilt = torch.zeros_like(running), torch.zeros(env.num_envs)
    for _ in range(steps):
        td.set("action", action)
        td = env.step(td)
        g = mu.projected_gravity(env.root.qpos()[:, 3:7].float())
        tilt = torch.where(running, torch.maximum(tilt, torch.rad2deg(torch.arccos((-g[:, 2]).clamp(-1, 1)))), tilt)
        done = td["next", "done"].squeeze(-1)
        fell |= running & done & env.ended_by["fall"].bool()
        running &= ~done
        td = td["next"]
    return fell, tilt


def _harness_env(*overrides: str, num_envs: int = 8):
    off = [f"task.terminations.{k}=null" for k in
           ("ball_displacement", "illegal_ball_contact", "ball_force", "support_foot_motion")]
    return _football_env(*off, *overrides, num_envs=num_envs)


def test_balance_assist_holds_a_raised_leg_pose_up_only_in_training():
    """`curriculum.balance_assist` (envs/assist.py): held by its PD targets alone, the raised-leg pose falls
    within 1.2 s in every env; with the harness (K 300 N m/rad, H 3000 N/m) none falls and the pelvis tilts
    < 20 deg; halfway through the ramp the strength is 1/2; at its end and outside training the robot falls
    as without it (nothing left applied)."""
    plain = _harness_env()
    env = _harness_env("curriculum.balance_assist={tilt_stiffness:300.0,height_stiffness:3000.0,"
                       "ramp_iterations:[10,19]}")
    try:
        plain.set_training_iteration(1)
        fell, _ = _raised_leg_tilts(plain)
        assert bool(fell.all())
        env.set_training_iteration(1)
        assert env.curriculum()["curriculum/balance_assist"] == 1.0
        fell, tilt = _raised_leg_tilts(env)
        assert not bool(fell.any()) and float(tilt.max()) < 20.0, tilt
        env.set_training_iteration(14)
        assert env.curriculum()["curriculum/balance_assist"] == pytest.approx(0.5)
        xfrc = env.sim.view("xfrc_applied")
        env.task.pre_physics(None)  # mid-ramp, on the state the held pose ended in: a wrench is applied ...
        assert bool((xfrc[:, env.robot.base_body, 2:6] != 0.0).any())
        env.set_training_iteration(19)
        env.task.pre_physics(None)  # ... and the ramp's end takes it all away, without a reset in between
        assert bool((xfrc == 0.0).all())
        for it in (19, None):
            env.set_training_iteration(it)
            assert env.curriculum()["curriculum/balance_assist"] == 0.0
            fell, _ = _raised_leg_tilts(env)
            assert bool(fell.all())
            assert bool((env.sim.view("xfrc_applied") == 0.0).all())
        assert "curriculum/balance_assist" not in plain.curriculum()
    finally:
        plain.close(), env.close()


def test_balance_assist_wrench_by_hand():
    """tau = K (z_b x e_z - 0.02 s omega_xy), f_z = H ((h0 - z) - 0.02 s v_z) below h0 only, from the base's
    state: a base tilted by theta about x spinning at omega_body = (1, 0, 2) rad/s."""
    import math

    from blinddex.envs.assist import BalanceAssist

    env = _harness_env("curriculum.balance_assist={tilt_stiffness:300.0,height_stiffness:3000.0,"
                       "ramp_iterations:[10,20]}", num_envs=2)
    try:
        assist = env.task._assist
        assert isinstance(assist, BalanceAssist) and assist.height == 0.76
        env.set_training_iteration(1)
        th = 0.2
        qpos = torch.tensor([[0.0, 0.0, 0.66, math.cos(th / 2), math.sin(th / 2), 0.0, 0.0],
                             [0.0, 0.0, 0.80, 1.0, 0.0, 0.0, 0.0]], dtype=torch.float64)
        qvel = torch.tensor([[0.0, 0.0, -0.5, 1.0, 0.0, 2.0], [0.0, 0.0, -0.5, 0.0, 0.0, 0.0]], dtype=torch.float64)
        torque, force = assist.wrench(qpos, qvel)
        # up = (0, -sin th, cos th): up x e_z = (-sin th, 0, 0); omega_world = (1, -2 sin th, 2 cos th)
        expected = 300.0 * (torch.tensor([-math.sin(th), 0.0, 0.0]) - 0.02 * torch.tensor([1.0, -2 * math.sin(th), 0.0]))
        assert torch.allclose(torque[0], expected.double(), atol=1e-9)
        assert torch.allclose(torque[1], torch.zeros(3, dtype=torch.float64))  # upright, no spin
        assert float(force[0]) == pytest.approx(3000.0 * (0.10 + 0.02 * 0.5))
        assert float(force[1]) == 0.0  # above standing height: the harness hangs slack
    finally:
        env.close()


@pytest.mark.parametrize("task", ["suitcase", "skateboard"])
def test_balance_assist_harnesses_every_object_task(task):
    """The harness lives in `ObjectTask`: suitcase and skateboard carry it as football does (strength 1 before the
    ramp; after a few control steps at the default stance the pelvis sits below standing height, so the upward
    force is on); outside training nothing is applied. Walking has no harness: the entry is refused."""
    from blinddex.config.schema import validated
    from blinddex.envs import make_env

    cfg = compose_train(f"task={task}", "variant=privileged",
                        "curriculum.balance_assist={tilt_stiffness:300.0,height_stiffness:3000.0,"
                        "ramp_iterations:[10,20]}")
    env = make_env(cfg, num_envs=2, seed=0, nthread=1)
    try:
        env.set_training_iteration(1)
        assert env.curriculum()["curriculum/balance_assist"] == 1.0
        td = env.reset()
        for _ in range(5):
            td.set("action", torch.zeros(2, env.action_spec.shape[-1]))
            td = env.step(td)["next"]
        xfrc = env.sim.view("xfrc_applied")
        assert bool((xfrc[:, env.robot.base_body, 2] > 0.0).all())
        env.set_training_iteration(None)
        env.task.pre_physics(None)
        assert bool((xfrc == 0.0).all()) and env.curriculum()["curriculum/balance_assist"] == 0.0
    finally:
        env.close()
    with pytest.raises(ConfigError, match="curriculum.balance_assist=.* does nothing for task=locomotion"):
        validated(compose_train("task=locomotion", "curriculum.balance_assist={tilt_stiffness:300.0,"
                                "height_stiffness:3000.0,ramp_iterations:[10,20]}"))


@pytest.mark.parametrize("entry, message", [
    ("300.0", "curriculum.balance_assist must be {tilt_stiffness"),
    ("{tilt_stiffness:300.0,ramp_iterations:[0,10]}", "curriculum.balance_assist must be {tilt_stiffness"),
    ("{tilt_stiffness:-1.0,height_stiffness:0.0,ramp_iterations:[0,10]}", "tilt_stiffness must be a stiffness >= 0"),
    ("{tilt_stiffness:300.0,height_stiffness:true,ramp_iterations:[0,10]}", "height_stiffness must be a stiffness"),
    ("{tilt_stiffness:300.0,height_stiffness:0.0,ramp_iterations:[10,0]}", "balance_assist.ramp_iterations must be"),
    ("{tilt_stiffness:300.0,height_stiffness:0.0,ramp_iterations:null}", r"ramp_iterations must be \[start, full\]"),
])
def test_balance_assist_rejects_a_bad_entry(entry, message):
    with pytest.raises(ConfigError, match=message):
        _football_env(f"curriculum.balance_assist={entry}", num_envs=2)


def test_gated_slow_ball_is_damped_only_under_a_sole_over_it():
    """`task.ball.slow_ball_gate` h: the slow ball's damping D only while the right sole's centre is >= h over the
    ball centre and within a radius of it horizontally; a ball away from the sole rolls on as the real one (a
    side-press no longer holds it), a ball under a raised sole (the reverse curriculum's start: the sole 1-8 cm
    over its top, 0.12-0.19 m over its centre) is damped; no gate without the slow ball."""
    slow = "curriculum.object_damping={start_value:5.0,ramp_iterations:[10,20]}"
    env = _football_env(slow, "task.ball.slow_ball_gate=0.05", num_envs=4)
    on_ball = _football_env(slow, "task.ball.slow_ball_gate=0.05",
                            "curriculum.start_on_object={share:1.0,ramp_iterations:[10,20]}", num_envs=4)
    try:
        a = env.task.ball.qvel_adr
        env.set_training_iteration(1)
        env.reset()
        env.task.pre_physics(None)
        assert bool((env.task._dof_damping[:, a : a + 3] == 0.0).all())  # the sole far from the ball's top

        def rolled_gated():
            env.reset()
            ball, r = env.task.ball, float(env.task_cfg["ball"]["radius"])
            ball.set_pose(None, pos=torch.tensor([1.0, 0.0, r]), quat=torch.tensor([1.0, 0.0, 0.0, 0.0]))
            ball.set_velocity(None, lin=torch.tensor([1.0, 0.0, 0.0]), ang=torch.tensor([0.0, 1.0 / r, 0.0]))
            x0 = env._qpos[:, ball.qpos_adr].clone()
            env.sim.forward()
            for _ in range(50):  # 1 s of control steps, the gate evaluated before each
                env.task.pre_physics(None)
                env.sim.step(env.decimation)
            return env._qpos[:, ball.qpos_adr] - x0

        assert bool((rolled_gated() > 0.5).all())  # rolls on: ungated it would stop within ~0.14 m
        on_ball.set_training_iteration(1)
        on_ball.reset()
        on_ball.task.pre_physics(None)
        damping = on_ball.task._dof_damping[:, a : a + 3]
        assert torch.equal(damping, torch.full((4, 3), 5.0, dtype=damping.dtype))
        on_ball.set_training_iteration(None)  # evaluation: the real ball, whatever the sole
        on_ball.reset()
        on_ball.task.pre_physics(None)
        assert bool((on_ball.task._dof_damping[:, a : a + 3] == 0.0).all())
    finally:
        env.close(), on_ball.close()
    with pytest.raises(ConfigError, match="slow_ball_gate=0.05 gates the slow ball, which is off"):
        _football_env("task.ball.slow_ball_gate=0.05", num_envs=2)
    with pytest.raises(ConfigError, match="slow_ball_gate must be a height > 0"):
        _football_env(slow, "task.ball.slow_ball_gate=-0.1", num_envs=2)
