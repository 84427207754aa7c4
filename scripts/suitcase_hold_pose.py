"""Hold a reach pose as a constant action on the suitcase task and watch the right hand: a check of a start pose
for the actor (`algo.init_action_mean`, football's knee-up lever) before any training.

The pose is the reach solver's (`blinddex.envs.tasks.suitcase.solve_plate_pose`: waist and right arm, the plate
flat) for a point `above` m over and `behind` m nearer the robot than the gap under the bar of a case at
`task.case.spawn.first`, unrotated, on the middle table and case heights. It is printed as action units
(offset from q_default / action_scale), ready for `algo.init_action_mean`, and then held as every step's action
in `envs` episodes whose case stands there (a spawn ramp's first iteration), with or without the training
harness (`curriculum.balance_assist` at full strength). Every 0.2 s: the share of episodes still running, the
hand-to-gap distance and its x / z parts, the share touching the bar and the case, the case's tilt; at the end,
which terminations ended the episodes.

    .venv/bin/python scripts/suitcase_hold_pose.py above=0.15
    .venv/bin/python scripts/suitcase_hold_pose.py above=0.08 behind=0.05 harness=false seconds=3
    .venv/bin/python scripts/suitcase_hold_pose.py standing=true          # the zero action, for comparison
    .venv/bin/python scripts/suitcase_hold_pose.py above=0.15 task.table.height=[0.5,0.5]   # train overrides
"""

from __future__ import annotations

import math
from collections import Counter

from blinddex import cli
from blinddex.errors import exit_on_user_error

HARNESS = "curriculum.balance_assist={tilt_stiffness: 300.0, height_stiffness: 3000.0, ramp_iterations: [250, 500]}"


def solved_pose(env, task, above: float, behind: float, min_units: float = 0.2) -> dict[str, float]:
    """{joint: action units} of the reach joints that move at least `min_units`, for the plate flat at the gap's
    centre + (-behind, 0, above) (`first_case_reach`)."""
    import numpy as np

    from blinddex.envs.tasks import suitcase as sc

    target, fit, joints = sc.first_case_reach(env.model, env.robot.keyframe, task, offset=(-behind, 0.0, above))
    print(f"gap centre {np.round(target - np.array([-behind, 0.0, above]), 3).tolist()}; target {above:.2f} m above, "
          f"{behind:.2f} m nearer: plate {100 * fit.pos_err:.1f} cm from it, {fit.flat_deg:.0f} deg from flat")
    units = {j: v / env.action_scale for j, v in joints.items()}
    return {j: round(u, 2) for j, u in units.items() if abs(u) >= min_units}


def hold(env, pose: dict[str, float], seconds: float) -> tuple[int, Counter, list[dict[str, float]]]:
    """Run `pose` as the constant action of every env until `seconds` or every first episode has ended: (first
    episodes ended, {termination: episodes it ended} (an episode can end by more than one), a trace every 0.2 s
    over the episodes still running: {t, running, dist, dx, dz, bar, case, tilt_deg})."""
    import torch

    from blinddex.envs.tasks.suitcase import terms as st

    names = list(env.robot.joint_names)
    action = torch.zeros(env.num_envs, len(names))
    for j, v in pose.items():
        action[:, names.index(j)] = v
    ended, by, trace = 0, Counter(), []
    running = torch.ones(env.num_envs, dtype=torch.bool)
    td = env.reset()
    steps, every = round(seconds / env.dt), round(0.2 / env.dt)
    for t in range(1, steps + 1):
        td["action"] = action.clone()
        td = env.step(td)
        s = env.state()
        done = td["next", "done"].reshape(-1)
        ended += int((done & running).sum())
        for name, fired in env.ended_by.items():
            by[name] += int((fired & done & running).sum())
        if t % every == 0 and running.any():
            rel = (st.hand_frame(s)[0] - st.handle_gap_point(s))[running]
            c = s.contact_count
            tilt = torch.rad2deg(torch.acos(st.case_tilt_cos(s)[running].clamp(-1.0, 1.0)))
            trace.append({"t": t * env.dt, "running": float(running.float().mean()),
                          "dist": float(rel.norm(dim=-1).mean()), "dx": float(rel[:, 0].mean()),
                          "dz": float(rel[:, 2].mean()), "bar": float((c["rhand_bar"][running] > 0).float().mean()),
                          "case": float((c["rhand_case"][running] > 0).float().mean()), "tilt_deg": float(tilt.mean())})
        running &= ~done
        if not running.any():
            break
        td = env.step_mdp(td)
    return ended, by, trace


def train_overrides(harness: bool, extra: list[str]) -> list[str]:
    """The train config's overrides: every termination in full and the harness only as asked, whatever the
    workstation preset trains with (conf/scale_task/workstation_suitcase.yaml softens the case contact and sets a
    harness); `extra` last."""
    return ["task=suitcase", "variant=privileged", "logger=none", "scale=workstation",
            "curriculum.spawn_ramp_iterations=[100,300]", "curriculum.soft_terminations=null",
            HARNESS if harness else "curriculum.balance_assist=null", *extra]


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    from blinddex.config.overrides import compose_config
    from blinddex.envs import make_env
    from blinddex.errors import ConfigError

    parser = cli.parser_of(
        "scripts/suitcase_hold_pose.py", __doc__,
        cli.Key("above", 0.15, "the target this far above the gap's centre (m)", type=float, metavar="M"),
        cli.Key("behind", 0.0, "and this far nearer the robot (m, along -x)", type=float, metavar="M"),
        cli.Key("envs", 32, "episodes, one per environment", type=cli.positive(int), metavar="N"),
        cli.Key("seconds", 2.0, "how long the pose is held (s)", type=float, metavar="S"),
        cli.Key("harness", True, "the training harness at full strength (curriculum.balance_assist)", switch=True),
        cli.Key("standing", False, "hold the zero action instead (q_default: the standing start), for comparison",
                switch=True),
        cli.Key("seed", 3, "environment seed", type=cli.non_negative_int, metavar="N"),
        cli.Key("overrides", positional=True, nargs="*", metavar="KEY=VALUE", help="train config overrides"),
        passthrough="overrides")
    args = parser.parse(argv)
    bare = [o for o in args.overrides if "=" not in o]
    if bare:
        parser.error(f"{bare[0]!r} is neither a key nor a train override key=value")
    if not (math.isfinite(args.seconds) and args.seconds > 0):
        raise ConfigError(f"seconds={args.seconds}: must be a positive number of seconds")
    cfg = compose_config("train", train_overrides(args.harness, args.overrides))
    env = make_env(cfg, num_envs=args.envs, seed=args.seed, nthread=1)
    env.set_training_iteration(0)  # the spawn ramp's start: every case at spawn.first, unrotated
    pose = {} if args.standing else solved_pose(env, cfg["task"], args.above, args.behind)
    print("algo.init_action_mean={" + ", ".join(f"{j}: {v}" for j, v in pose.items()) + "}")
    ended, by, trace = hold(env, pose, args.seconds)
    for r in trace:
        print(f"t {r['t']:4.1f} s  running {r['running']:4.2f}  hand to gap {r['dist']:.3f} m (x {r['dx']:+.3f}, "
              f"z {r['dz']:+.3f})  bar {r['bar']:4.2f}  case {r['case']:4.2f}  tilt {r['tilt_deg']:4.1f} deg")
    print(f"{ended} of {args.envs} episodes ended within {args.seconds:g} s"
          + (": by " + ", ".join(f"{k} {v}" for k, v in by.most_common() if v) if ended else ""))
    env.close()


if __name__ == "__main__":
    main()
