"""The right hand's reach over the suitcase spawn box: for every corner (case x, y, yaw, table height, case size)
the waist and right arm are solved (damped least squares, pelvis and legs at the standing start) to lay the
hand's plate flat at the centre of the gap under the bar. Prints one line per distinct gap centre: how far the
plate stays short of it, or how much farther (along +x) it could still reach; exit status 1 if any corner is
out of reach. With `pose` first: the solved pose at `task.case.spawn.first` (the middle table and case heights),
as offsets from q_default of the joints that move most, ready for `task.rewards.joint_pose` (a pose prior).

    .venv/bin/python scripts/suitcase_reach.py [Hydra overrides, e.g. task.case.spawn.x=[0.48,0.70]]
    .venv/bin/python scripts/suitcase_reach.py pose [Hydra overrides]
"""

from __future__ import annotations

import sys

import numpy as np


def spare_reach(model, data, target, hand_offset, step: float = 0.005, most: float = 0.05) -> float:
    """How much farther along +x than `target` the plate still lies flat within 5 mm (m, up to `most`)."""
    from blinddex.envs.tasks.suitcase import solve_plate_pose

    spare = 0.0
    while spare + step <= most + 1e-9:
        fit = solve_plate_pose(model, data, target + np.array([spare + step, 0.0, 0.0]), hand_offset=hand_offset)
        if fit.pos_err > 0.005 or fit.flat_deg > 5.0:
            break
        spare += step
    return spare


def reach_pose(model, keyframe: int, task, min_offset: float = 0.25) -> dict[str, float]:
    """The plate flat at the gap of a case at `task.case.spawn.first` (`first_case_reach`): {joint: offset from
    the keyframe (rad)} for the reach joints that move at least `min_offset`."""
    from blinddex.envs.tasks import suitcase as sc

    target, fit, joints = sc.first_case_reach(model, keyframe, task)
    print(f"gap centre {np.round(target, 3).tolist()}: plate {100 * fit.pos_err:.1f} cm from it, "
          f"{fit.flat_deg:.0f} deg from flat, long axis {fit.across_deg:.0f} deg from across the bar")
    return {j: round(v, 2) for j, v in joints.items() if abs(v) >= min_offset}


def main(argv: list[str]) -> int:
    import mujoco

    from blinddex.config.overrides import compose_config
    from blinddex.envs import make_env
    from blinddex.envs.tasks import suitcase as sc

    pose = bool(argv) and argv[0] == "pose"
    cfg = compose_config("train", ["task=suitcase", "variant=privileged", "logger=none", *argv[pose:]])
    task = cfg["task"]
    env = make_env(cfg, num_envs=1, seed=0, nthread=1)
    model = env.model
    if pose:
        offsets = reach_pose(model, env.robot.keyframe, task)
        print("pose: {" + ", ".join(f"{j}: {v}" for j, v in offsets.items()) + "}")
        env.close()
        return 0
    rows = sc.spawn_reach(model, env.robot.keyframe, task)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, env.robot.keyframe)
    c = task["case"]
    seen, short = set(), 0
    print(f"{'x':>5} {'y':>6} {'table':>6} {'height':>6} {'gap z':>6}  reach")
    for r in rows:
        key = (r["x"], r["y"], round(r["table_top"] + r["height"], 9))
        if key in seen:
            continue
        seen.add(key)
        target = sc.gap_centre(r["x"], r["y"], r["table_top"], r["height"], float(c["recess_depth"]),
                               float(c["bar_radius"]))
        if r["reached"]:
            spare = spare_reach(model, data, target, task["hand"]["pos"])
            verdict = f"reached, {100 * spare:.1f} cm to spare" + ("+" if spare >= 0.05 - 1e-9 else "")
        else:
            short += sum(1 for q in rows if (q["x"], q["y"], round(q["table_top"] + q["height"], 9)) == key)
            verdict = f"OUT OF REACH by {100 * r['pos_err']:.1f} cm (plate {r['flat_deg']:.0f} deg from flat)"
        print(f"{r['x']:5.2f} {r['y']:+6.2f} {r['table_top']:6.2f} {r['height']:6.2f} {target[2]:6.3f}  {verdict}")
    print(f"{len(rows) - short} of {len(rows)} corners within reach (yaw, thickness and length do not move the gap)")
    env.close()
    return 1 if short else 0


if __name__ == "__main__":
    from blinddex.errors import exit_on_user_error

    sys.exit(exit_on_user_error(main)(sys.argv[1:]))
