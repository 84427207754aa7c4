"""Where a football policy's right sole touches the ball: runs a checkpoint's deterministic policy for one episode
per environment, under the training curriculum of a given iteration (the slow ball's damping, the loosened
terminations) or the evaluation's task, and prints, over the control steps with right-foot contact, the sole
centre's height above the ball centre and its horizontal distance to it (a sole on the ball's top is ~0.11 m
above the centre; a foot on the floor pressing the ball's side is ~0.1 m below it).

    .venv/bin/python scripts/football_touches.py RUN [checkpoint=FILE] [iteration=N|none] [envs=128] [seed=7]

RUN is a football run directory (its config.yaml; its checkpoint.pt unless `checkpoint=` names another file).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

USAGE = __doc__.strip().splitlines()[-3]


def touch_geometry(env, actor) -> dict[str, np.ndarray | float]:
    """One episode per environment of `env` under `actor` (deterministic): per contact step, the sole centre's
    height above the ball centre and its horizontal distance (m); per episode, the contact time (s)."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from blinddex.envs.tasks.football import terms as fb

    n = env.num_envs
    over, horizontal = [], []
    running = torch.ones(n, dtype=torch.bool)  # still in its first episode
    contact_s = torch.zeros(n)
    td = env.reset()
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(env.max_episode_steps):
            td = actor(td)
            td, td_next = env.step_and_maybe_reset(td)
            s = env.state()
            touching = s.task_state.foot_ball_contact & running  # the state after this step (before any reset)
            sole, ball = fb.kick_foot_point(s), fb.ball_pos_w(s)
            over.append((sole[touching, 2] - ball[touching, 2]).numpy())
            horizontal.append((sole[touching, :2] - ball[touching, :2]).norm(dim=-1).numpy())
            contact_s += touching.float() * env.dt
            running &= ~td["next", "done"].reshape(-1)
            td = td_next
            if not running.any():
                break
    return {"over": np.concatenate(over), "horizontal": np.concatenate(horizontal), "contact_s": contact_s.numpy()}


def main(argv: list[str]) -> int:
    import yaml

    from blinddex.checkpoint import Checkpoint
    from blinddex.envs import make_env
    from blinddex.evaluate import load_policy

    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if argv else 2
    run, opts = Path(argv[0]), dict(a.split("=", 1) for a in argv[1:] if "=" in a)
    unknown = [a for a in argv[1:] if "=" not in a or a.split("=", 1)[0] not in ("checkpoint", "iteration", "envs", "seed")]
    if unknown or not (run / "config.yaml").is_file():
        print(f"football_touches: {'unknown argument ' + unknown[0] if unknown else f'{run} holds no config.yaml'}; "
              f"usage: {USAGE.strip()}", file=sys.stderr)
        return 2
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    env = make_env(cfg, num_envs=int(opts.get("envs", 128)), seed=int(opts.get("seed", 7)), nthread=0)
    iteration = opts.get("iteration", "none")
    if iteration != "none":
        env.set_training_iteration(int(iteration))
    actor, _ = load_policy(cfg, Checkpoint.load(opts.get("checkpoint", run / "checkpoint.pt")), env)
    g = touch_geometry(env, actor)
    c = g["contact_s"]
    print(f"{run} ({'training curriculum of iteration ' + iteration if iteration != 'none' else 'evaluation'}): "
          f"{len(g['over'])} contact steps over {len(c)} episodes; contact {c.mean():.3f} s per episode, "
          f"> 1 s in {(c > 1.0).mean() * 100:.1f} % of them")
    if len(g["over"]):
        q = lambda a: " / ".join(f"{v:.3f}" for v in np.percentile(a, [10, 50, 90]))  # noqa: E731
        print(f"  sole centre above the ball centre (m), p10 / p50 / p90: {q(g['over'])}")
        print(f"  sole centre to ball centre, horizontal (m), p10 / p50 / p90: {q(g['horizontal'])}")
        print(f"  contact steps with the sole >= 0.05 m above the ball centre: {(g['over'] >= 0.05).mean() * 100:.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
