"""Render one episode of a policy (or of zero / random actions) to an MP4 and a strip of PNG frames.

    python -m blinddex.render --run runs/football/blind_se/seed0 --seconds 6      # frames.png + episode.mp4
    python -m blinddex.render --task football --actions random --seconds 2       # no run needed
    python -m blinddex.render --task locomotion --seconds 1 --no-video

Where the run has a state estimator whose target is an object's position (football), the estimated object is
drawn as a transparent green sphere beside the true one (red), as in the paper's figures; the strip's titles
give the time and the estimator's error.

Needs an OpenGL context: MUJOCO_GL=egl (set by default here) works headless where libEGL is installed.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco: headless rendering

from blinddex.errors import BlindDexError, exit_on_user_error  # noqa: E402  (imports no mujoco)

ESTIMATE_RGBA = (0.1, 0.9, 0.2, 0.35)  # transparent green, the paper's colour for estimates


def _config(run: Path | None, task: str, variant: str | None) -> tuple[dict[str, Any], dict[str, Any] | None]:
    from blinddex.checkpoint import Checkpoint
    from blinddex.runs import read_run_config

    if run is not None:
        return read_run_config(run), Checkpoint.load(run / "checkpoint.pt")
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from blinddex.config import CONF_DIR
    from blinddex.envs.registry import check_task_variant, get_task

    variant = variant or get_task(task).variants[0]
    check_task_variant(task, variant)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("train", [f"task={task}", f"variant={variant}", "logger=none"])
    return OmegaConf.to_container(cfg, resolve=True), None


def _add_marker(scene, kind: str, pos: np.ndarray, mat: np.ndarray | None, size, rgba) -> None:
    """Append a geom (`kind`: sphere, box, ...) to the renderer's scene (drawn with the next render)."""
    import mujoco

    if scene.ngeom >= scene.maxgeom:
        return
    geom = getattr(mujoco.mjtGeom, f"mjGEOM_{kind.upper()}")
    mujoco.mjv_initGeom(scene.geoms[scene.ngeom], geom, np.asarray(size, dtype=np.float64),
                        np.asarray(pos, dtype=np.float64), (np.eye(3) if mat is None else np.asarray(mat)).ravel(),
                        np.asarray(rgba, dtype=np.float32))
    scene.ngeom += 1


def render_episode(run: Path | None, task: str, seconds: float, frames: int, out_png: Path,
                   out_mp4: Path | None, size: int = 360, actions: str = "zero", variant: str | None = None,
                   seed: int = 0) -> dict[str, Any]:
    """Simulate one episode (the run's deterministic policy, else `actions`), write the video and the strip.

    Returns {"png", "mp4", "steps", "estimate_err"}: the paths, the steps simulated, and the estimator's
    error per rendered step (the object's units scaled as the task reports them, e.g. cm), if any.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from blinddex.envs import make_env
    from blinddex.evaluate import load_policy

    cfg, ckpt = _config(run, task, variant)
    env = make_env(cfg, num_envs=1, seed=seed, nthread=1, visual=True, backend="batch")  # one env: C MuJoCo
    policy, estimator = load_policy(cfg, ckpt, env) if ckpt is not None else (None, None)
    gen = torch.Generator().manual_seed(seed)
    td = env.reset()
    # the model with this simulation's own fields (randomized sizes, masses) as the reset drew them: the
    # renderer draws geoms from it
    model, data = env.sim.get_model(0), mujoco.MjData(env.model)
    renderer = mujoco.Renderer(model, size, size)
    cam = mujoco.MjvCamera()
    view = env.task.camera
    if "lookat" in view:  # a fixed view of the task's workspace
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = view["lookat"]
    else:  # follow the pelvis
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = env.robot.base_body
    cam.distance, cam.elevation, cam.azimuth = view["distance"], view["elevation"], view["azimuth"]
    steps = min(int(round(seconds / env.dt)), env.max_episode_steps)
    keep = set(np.linspace(0, steps - 1, frames).round().astype(int).tolist())
    video, strip, titles, errors = [], [], [], []
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for t in range(steps):
            s = env.state()
            markers = []
            if estimator is not None:
                est = estimator.estimate(td["policy"])
                markers = env.task.estimate_marker(s, est)
                target = td["estimator_target"]
                (sl, scale), = list(env.estimator_error_groups.values())[:1]
                errors.append(float(scale * (est[:, sl] - target[:, sl]).norm(dim=-1)[0]))
            env.sim.get_data(0, data)
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            for mk in markers:
                _add_marker(renderer.scene, mk.kind, mk.pos[0].double().numpy(),
                            None if mk.mat is None else mk.mat[0].double().numpy(), mk.size, ESTIMATE_RGBA)
            image = renderer.render().copy()
            video.append(image)
            if t in keep:
                strip.append(image)
                titles.append(f"t = {t * env.dt:.2f} s" + (f", err {errors[-1]:.1f} {env.task.estimate_unit}"
                                                           if errors and env.task.estimate_unit else ""))
            if policy is not None:
                td = policy(td)
            elif actions == "random":
                td = td.set("action", 0.5 * torch.randn(1, env.action_dim, generator=gen))
            else:
                td = td.set("action", torch.zeros(1, env.action_dim))
            td = env.step(td)["next"]
            if bool(td["done"].any()):
                break
    renderer.close()
    env.close()
    _save_strip(strip, titles, out_png)
    if out_mp4 is not None:
        import imageio.v2 as imageio

        with imageio.get_writer(out_mp4, fps=round(1.0 / env.dt), codec="libx264", quality=7,
                                macro_block_size=8) as writer:
            for image in video:
                writer.append_data(image)
    return {"png": out_png, "mp4": out_mp4, "steps": len(video), "estimate_err": errors}


def _save_strip(images: list[np.ndarray], titles: list[str], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(images), figsize=(2.6 * len(images), 2.9), squeeze=False)
    for ax, image, title in zip(axes[0], images, titles):
        ax.imshow(image)
        ax.set_title(title, fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    from blinddex.config import ArgumentParser, key_value_args, non_negative_int, positive

    parser = ArgumentParser(prog="python -m blinddex.render", description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, default=None, help="run directory (default: no policy, see --actions)")
    parser.add_argument("--task", default="locomotion", help="task when no run is given")
    parser.add_argument("--variant", default=None, help="variant when no run is given (default: the task's first)")
    parser.add_argument("--actions", choices=("zero", "random"), default="zero",
                        help="actions when no run is given: zero (hold q_default) or random N(0, 0.5^2)")
    parser.add_argument("--seconds", type=positive(float), default=2.0, help="episode length to render (capped at its time-out)")
    parser.add_argument("--frames", type=positive(int), default=6, help="frames in the PNG strip")
    parser.add_argument("--size", type=positive(int), default=360, help="frame width and height in pixels")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="environment seed (initial state, object placement)")
    parser.add_argument("--out", type=Path, default=None, help="PNG path (default <run>/frames.png or frames.png)")
    parser.add_argument("--video", type=Path, default=None, help="MP4 path (default: the PNG's name with .mp4)")
    parser.add_argument("--no-video", action="store_true", help="write the PNG strip only")
    args = parser.parse_args(key_value_args(argv, ()))
    out = args.out or ((args.run / "frames.png") if args.run else Path("frames.png"))
    video = None if args.no_video else (args.video or out.with_suffix(".mp4"))
    try:
        res = render_episode(args.run, args.task, args.seconds, args.frames, out, video, args.size, args.actions,
                             args.variant, args.seed)
    except BlindDexError:  # an unknown task or variant, an unreadable run: its own one line
        raise
    except Exception as exc:  # no OpenGL context (or a failing video writer): say which
        print(f"error: could not render ({type(exc).__name__}: {' '.join(str(exc).split())})", file=sys.stderr)
        sys.exit(2)
    print(f"frames: {res['png']}" + (f"\nvideo: {res['mp4']} ({res['steps']} steps)" if res["mp4"] else ""))


if __name__ == "__main__":
    main()
