"""Render a policy (or zero actions) in one simulation to a strip of PNG frames, to look at what is trained.

    python -m blinddex.render --run runs/locomotion/imu_pe/seed0 --seconds 3 --out frames.png
    python -m blinddex.render --task locomotion --seconds 1            # zero actions, no run needed

Needs an OpenGL context: MUJOCO_GL=egl (set by default here) works headless where libEGL is installed.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np


def render_strip(run: Path | None, task: str, seconds: float, frames: int, out: Path, size: int = 320) -> Path:
    """Simulate one episode with the run's deterministic policy (zero actions without a run), save `frames`
    evenly spaced frames side by side as one PNG."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco
    import torch
    import yaml
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from blinddex.envs import make_env

    if run is not None:
        from blinddex.algos.ppo import make_networks
        from blinddex.runs import load_checkpoint

        cfg = yaml.safe_load((run / "config.yaml").read_text())
        ckpt = load_checkpoint(run / "checkpoint.pt")
        d = ckpt["dims"]
        nets = make_networks(d["policy"], d["critic"], d["action"], cfg["algo"])
        nets.actor.load_state_dict(ckpt["ppo"]["actor"])
        actor = nets.actor.eval()
    else:
        from blinddex.config import CONF_DIR
        from hydra import compose, initialize_config_dir
        from omegaconf import OmegaConf

        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = OmegaConf.to_container(compose("train", [f"task={task}", "logger=none"]), resolve=True)
        actor = None
    env = make_env(cfg, num_envs=1, seed=0, nthread=1, visual=True)
    renderer = mujoco.Renderer(env.model, size, size)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = env.robot.base_body
    cam.distance, cam.elevation, cam.azimuth = 2.6, -15.0, 135.0
    steps = int(round(seconds / env.dt))
    keep = set(np.linspace(0, steps - 1, frames).round().astype(int).tolist())
    images = []
    td = env.reset()
    model, data = env.sim.get_model(0), mujoco.MjData(env.model)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for t in range(steps):
            td = actor(td) if actor is not None else td.set("action", torch.zeros(1, env.robot.nu))
            td = env.step(td)["next"]
            if t in keep:
                env.sim.get_data(0, data)
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera=cam)
                images.append(renderer.render().copy())
            if bool(td["done"].any()):
                break
    renderer.close()
    strip = np.concatenate(images, axis=1)
    import matplotlib.image

    matplotlib.image.imsave(out, strip)
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m blinddex.render", description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, default=None, help="run directory (default: zero actions)")
    parser.add_argument("--task", default="locomotion", help="task when no run is given")
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--frames", type=int, default=6)
    parser.add_argument("--out", type=Path, default=None, help="PNG path (default <run>/frames.png or frames.png)")
    args = parser.parse_args(argv)
    out = args.out or ((args.run / "frames.png") if args.run else Path("frames.png"))
    try:
        print(f"frames: {render_strip(args.run, args.task, args.seconds, args.frames, out)}")
    except Exception as exc:  # no GL context, unreadable run
        print(f"error: could not render ({type(exc).__name__}: {exc})", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
