"""Where a suitcase policy's right plate is while it touches the bar: a run's checkpoint acting deterministically
in `episodes` evaluation episodes (the run's config, evaluation seed), each followed to its first end; at every
control step with the plate on the bar, the plate's centre in the case's frame (x through the case's thickness,
+ away from the robot; z from the case's top). Printed: the touching steps, the 10/25/50/75/90 % quantiles of x and
z (cm), and the share of the touching steps with the plate under the bar (its centre below the bar's axis, the
eval's `under_bar` condition) and with it also within the plate's half length of the bar's axis (spanning
under it). The gap's centre is 3.1 cm below the top, the bar's axis 1.1 cm, a plate resting on the bar +0.6 cm.

    .venv/bin/python scripts/suitcase_bar_contact.py run=~/blinddex-runs/suitcase/privileged/s8_seed0
"""

from __future__ import annotations

from pathlib import Path

from blinddex import cli
from blinddex.errors import exit_on_user_error

QUANTILES = (0.1, 0.25, 0.5, 0.75, 0.9)


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    args = cli.parse(argv, "scripts/suitcase_bar_contact.py", __doc__,
                     cli.Key("run", type=Path, positional=True, help="a suitcase run directory (its checkpoint.pt)"),
                     cli.Key("episodes", 64, "episodes, one per environment", type=cli.positive(int), metavar="N"),
                     cli.Key("seed", 1000, "evaluation seed", type=cli.non_negative_int, metavar="N"))
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from blinddex.checkpoint import Checkpoint
    from blinddex.envs import math_utils as mu
    from blinddex.envs.tasks.suitcase import terms as st
    from blinddex.errors import ConfigError
    from blinddex.envs import make_env
    from blinddex.evaluate import load_policy
    from blinddex.runs import read_run_config

    run = args.run.expanduser()
    cfg = read_run_config(run)
    if cfg["task"]["name"] != "suitcase":
        raise ConfigError(f"run={run}: a {cfg['task']['name']} run; this script reads suitcase runs")
    n = args.episodes
    env = make_env(cfg, num_envs=n, seed=args.seed, nthread=1)
    policy, _ = load_policy(cfg, Checkpoint.load(run / "checkpoint.pt"), env)
    half_length = float(cfg["task"]["hand"]["half_size"][0])
    found, ended = [], torch.zeros(n, dtype=torch.bool)
    td = env.reset()
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(env.max_episode_steps):
            td, nxt = env.step_and_maybe_reset(policy(td))
            s = env.state()
            rel = mu.quat_rotate_inverse(st.case_quat_w(s).float(), st.hand_frame(s)[0] - st.case_pos_w(s).float())
            rel[:, 2] -= s.task_state.case_size[:, 2] / 2
            done = td["next", "done"].reshape(-1)
            touching = (s.contact_count["rhand_bar"] > 0) & ~ended & ~done  # a done row's state is its reset's
            found.append(torch.cat([rel[touching], st.plate_under_bar(s)[touching, None].float()], -1))
            ended |= done
            if ended.all():
                break
            td = nxt
    env.close()
    r = torch.cat(found)
    print(f"{run}: {len(r)} control steps with the plate on the bar in {n} episodes")
    if not len(r):
        return
    q = torch.tensor(QUANTILES)
    print("x (cm) quantiles 10/25/50/75/90 %:", [round(v, 1) for v in (100 * r[:, 0].quantile(q)).tolist()])
    print("z from the top (cm):            ", [round(v, 1) for v in (100 * r[:, 2].quantile(q)).tolist()])
    under = r[:, 3] > 0
    print(f"under the bar: {float(under.float().mean()):.2f} of those steps; also within {100 * half_length:.1f} cm "
          f"of its axis: {float((under & (r[:, 0].abs() < half_length)).float().mean()):.2f}")


if __name__ == "__main__":
    main()
