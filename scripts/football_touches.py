"""Where a football policy's right sole touches the ball: runs a checkpoint's deterministic policy for one episode
per environment, under the training curriculum of a given iteration (the slow ball's damping, the loosened
terminations) or the evaluation's task, and prints, over the control steps with right-foot contact, the sole
centre's height above the ball centre and its horizontal distance to it (a sole on the ball's top is ~0.11 m
above the centre; a foot on the floor pressing the ball's side is ~0.1 m below it).

    .venv/bin/python scripts/football_touches.py RUN [checkpoint=FILE] [iteration=N] [envs=128] [seed=7]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from blinddex import cli
from blinddex.errors import ConfigError, exit_on_user_error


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
            td = env.step(actor(td))  # no reset: the state after this step, an episode's last one included
            s = env.state()
            touching = s.task_state.foot_ball_contact & running
            sole, ball = fb.kick_foot_point(s), fb.ball_pos_w(s)
            over.append((sole[touching, 2] - ball[touching, 2]).numpy())
            horizontal.append((sole[touching, :2] - ball[touching, :2]).norm(dim=-1).numpy())
            contact_s += touching.float() * env.dt
            running &= ~td["next", "done"].reshape(-1)  # a finished episode's env steps on, left out from here
            if not running.any():
                break
            td = env.step_mdp(td)
    return {"over": np.concatenate(over), "horizontal": np.concatenate(horizontal), "contact_s": contact_s.numpy()}


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    from blinddex.checkpoint import Checkpoint
    from blinddex.envs import make_env
    from blinddex.evaluate import load_policy
    from blinddex.runs import read_run_config

    args = cli.parse(
        argv, "scripts/football_touches.py", __doc__,
        cli.Key("run", type=Path, positional=True, required=True, help="a football run directory"),
        cli.Key("checkpoint", None, "checkpoint file (default: the run's checkpoint.pt)", type=Path, metavar="FILE"),
        cli.Key("iteration", None, "play the training curriculum of this iteration (default: the evaluation)",
                type=cli.positive(int), metavar="N"),
        cli.Key("envs", 128, "episodes, one per environment", type=cli.positive(int), metavar="N"),
        cli.Key("seed", 7, "environment seed", type=cli.non_negative_int, metavar="N"))
    cfg = read_run_config(args.run)
    if cfg["task"]["name"] != "football":
        raise ConfigError(f"run={args.run} is a {cfg['task']['name']} run; this probe reads football's ball")
    ckpt = Checkpoint.load(args.checkpoint or args.run / "checkpoint.pt")
    env = make_env(cfg, num_envs=args.envs, seed=args.seed, nthread=0)
    if args.iteration is not None:
        env.set_training_iteration(args.iteration)
    actor, _ = load_policy(cfg, ckpt, env)
    g = touch_geometry(env, actor)
    c, where = g["contact_s"], (f"training curriculum of iteration {args.iteration}" if args.iteration else "evaluation")
    print(f"{args.run} ({where}): {len(g['over'])} contact steps over {len(c)} episodes; contact {c.mean():.3f} s "
          f"per episode, > 1 s in {(c > 1.0).mean() * 100:.1f} % of them")
    if len(g["over"]):
        def q(a):
            return " / ".join(f"{v:.3f}" for v in np.percentile(a, [10, 50, 90]))
        print(f"  sole centre above the ball centre (m), p10 / p50 / p90: {q(g['over'])}")
        print(f"  sole centre to ball centre, horizontal (m), p10 / p50 / p90: {q(g['horizontal'])}")
        print(f"  contact steps with the sole >= 0.05 m above the ball centre: {(g['over'] >= 0.05).mean() * 100:.1f} %")


if __name__ == "__main__":
    main()
