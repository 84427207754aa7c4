"""Render a policy (or zero / random actions) for a fixed time, one or several environments, to an MP4 and a PNG strip.

    python -m blinddex.render run=runs/football/blind_se/seed0 seconds=6          # frames.png + frames.mp4
    python -m blinddex.render --run R --envs 4 --seconds 10 --size 240 --fps 25   # a 2x2 grid of 4 envs
    python -m blinddex.render task=football actions=random seconds=2             # no run needed
    python -m blinddex.render --task locomotion --seconds 1 --no-video

The video lasts the requested time whatever happens: an episode that ends (a fall or another termination, a
time-out) is reset and the video goes on; for the next seconds that tile says so ("env 2: fell at 1.92 s, reset",
the termination term that ended it, from the env's `ended_by/*` statistics). Each tile is labelled with its env
index, the elapsed time and its resets so far. The PNG strip's frames are spread evenly over the whole video.

Where the run has a state estimator whose target is an object's position (football), the estimated object is
drawn as a transparent green sphere beside the true one (red), as in the paper's figures; the labels give the
estimator's error.

Needs an OpenGL context: MUJOCO_GL=egl (set by default here) works headless where libEGL is installed.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import blinddex.config  # noqa: E402,F401  (first: an unknown MUJOCO_GL set aside before mujoco is imported)

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco: headless rendering

from blinddex.errors import BlindDexError, ConfigError, exit_on_user_error  # noqa: E402  (imports no mujoco)


def check_gl(what: str) -> None:
    """Rendering can start: MUJOCO_GL names an OpenGL platform (egl, osmesa, glx, glfw), not one MuJoCo refuses
    (`blinddex.config` set an unknown value aside so that the simulation runs without OpenGL) nor `disable`.
    One error naming what asked to render (`what`) otherwise; checked before any work."""
    from blinddex.config import INVALID_MUJOCO_GL

    value = os.environ.get(INVALID_MUJOCO_GL) or os.environ.get("MUJOCO_GL", "")
    if os.environ.get(INVALID_MUJOCO_GL) or value.lower().strip() in ("disable", "disabled", "off", "false", "0"):
        raise ConfigError(f"{what} renders with OpenGL, but MUJOCO_GL={value} names no platform MuJoCo can render "
                          f"with: set MUJOCO_GL=egl (headless), osmesa (software) or glfw (a display)")


ESTIMATE_RGBA = (0.1, 0.9, 0.2, 0.35)  # transparent green, the paper's colour for estimates
NOTICE_S = 2.0  # how long a tile shows why its last episode ended (video seconds)
# the shadow map's size in texels: the G1 model asks for 4096, which a software OpenGL (Mesa's llvmpipe, on
# machines without a GPU) draws in 0.39 CPU-s per 240 px tile; 1024 looks the same at these sizes in 0.28 s
SHADOW_SIZE = 1024


def _config(run: Path | None, task: str, variant: str | None,
            overrides: Sequence[str] = ()) -> tuple[dict[str, Any], dict[str, Any] | None]:
    from blinddex.checkpoint import Checkpoint
    from blinddex.runs import read_run_config

    if run is not None:
        return read_run_config(run), Checkpoint.load(run / "checkpoint.pt")
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from blinddex.config import CONF_DIR, register_schemas
    from blinddex.envs.registry import check_task_variant, get_task

    variant = variant or get_task(task).variants[0]
    check_task_variant(task, variant)
    register_schemas()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("train", [f"task={task}", f"variant={variant}", "logger=none", *overrides])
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


def ending_reason(ended_by: Sequence[str], truncated: bool) -> str:
    """How a tile's notice names the end of an episode: `ended_by` lists the termination terms that ended it (in
    the task's order; `fall` first in every task), `truncated` a time-out."""
    if not ended_by:
        return "timed out" if truncated else "ended"
    name = ended_by[0]
    return {"fall": "fell", "diverged": "simulation diverged"}.get(name, name.replace("_", " "))


def grid_shape(n: int) -> tuple[int, int]:
    """(rows, columns) of the grid that shows `n` environments: as square as possible, columns first."""
    cols = math.ceil(math.sqrt(n))
    return math.ceil(n / cols), cols


def _renderer(env, i: int, size: int):
    """A `size` x `size` renderer of simulation `i`, drawn from its own model (its randomized sizes and colours as
    its last reset drew them)."""
    import mujoco

    model = env.sim.get_model(i)
    model.vis.quality.shadowsize = min(int(model.vis.quality.shadowsize), SHADOW_SIZE)
    return mujoco.Renderer(model, size, size)


def _grid(tiles: list[np.ndarray], rows: int, cols: int) -> np.ndarray:
    """The tiles (row-major; blank ones added) as one image, with a 2 px dark line between neighbours."""
    size = tiles[0].shape[0]
    tiles = tiles + [np.full_like(tiles[0], 40)] * (rows * cols - len(tiles))
    image = np.concatenate([np.concatenate(tiles[r * cols:(r + 1) * cols], axis=1) for r in range(rows)], axis=0)
    for r in range(1, rows):
        image[r * size - 1:r * size + 1] = 20
    for c in range(1, cols):
        image[:, c * size - 1:c * size + 1] = 20
    return image


def _font(size_px: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size_px)  # a scalable font (Pillow >= 10.1 with FreeType)
    except (TypeError, AttributeError, OSError):
        return ImageFont.load_default()


def _draw_tile_text(image: np.ndarray, top: str, bottom: str | None, font) -> np.ndarray:
    """`image` with `top` (the tile's label) in its top-left corner and `bottom` (a notice) along its bottom,
    each white / yellow on a translucent dark band."""
    from PIL import Image, ImageDraw

    base = Image.fromarray(image).convert("RGBA")
    layer = Image.new("RGBA", base.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(layer)
    pad = max(2, base.size[1] // 80)
    for text, at_top, colour in ((top, True, (255, 255, 255, 255)), (bottom, False, (255, 220, 40, 255))):
        if not text:
            continue
        x0, y0, x1, y1 = draw.textbbox((0, 0), text, font=font)
        h = y1 - y0 + 2 * pad
        y = 0 if at_top else base.size[1] - h
        draw.rectangle((0, y, min(base.size[0], x1 - x0 + 2 * pad), y + h), fill=(0, 0, 0, 150))
        draw.text((pad - x0, y + pad - y0), text, font=font, fill=colour)
    return np.asarray(Image.alpha_composite(base, layer).convert("RGB"))


def render_video(run: Path | None, task: str, seconds: float, frames: int, out_png: Path,
                 out_mp4: Path | None, size: int = 360, actions: str = "zero", variant: str | None = None,
                 seed: int = 0, envs: int = 1, fps: float | None = None, crf: int = 26,
                 overrides: Sequence[str] = ()) -> dict[str, Any]:
    """Simulate `envs` environments for `seconds` (the run's deterministic policy, else `actions`), resetting each
    episode that ends, and write the video (a grid of `size` x `size` tiles, `fps` frames per second: the control
    rate by default) and the strip of `frames` frames spread over it. `overrides`: Hydra overrides of the config
    composed when no run is given (e.g. `task.episode_s=1`).

    Returns {"png", "mp4", "steps" (control steps simulated), "frames" (video frames), "fps", "frame_shape",
    "resets" (one record per ended episode: env, t_s (video time), episode_s, reason, ended_by, text),
    "frame_text" (per video frame, the texts drawn on its tiles), "strip_times" (video time of each strip frame,
    s), "estimate_err" (per control step, the estimator's error averaged over the envs, in the task's units, if
    the run has an estimator)}.
    """
    import mujoco
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from blinddex.envs import make_env
    from blinddex.evaluate import load_policy

    cfg, ckpt = _config(run, task, variant, overrides)
    env = make_env(cfg, num_envs=envs, seed=seed, nthread=1, visual=True, backend="batch")  # C MuJoCo
    steps = round(seconds / env.dt)
    control_rate = 1.0 / env.dt
    stride = max(1, round(control_rate / fps)) if fps else 1  # control steps per video frame
    if steps < 1:
        env.close()
        raise ConfigError(f"--seconds {seconds:g} is shorter than one control step ({env.dt:g} s)")
    n_video = math.ceil(steps / stride)
    video_fps = control_rate / stride
    keep = np.unique(np.linspace(0, n_video - 1, min(frames, n_video)).round().astype(int)).tolist()
    policy, estimator = load_policy(cfg, ckpt, env) if ckpt is not None else (None, None)
    gen = torch.Generator().manual_seed(seed)
    unit = env.task.estimate_unit

    cam = mujoco.MjvCamera()
    view = env.task.camera
    if "lookat" in view:  # a fixed view of the task's workspace
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = view["lookat"]
    else:  # follow the pelvis
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = env.robot.base_body
    cam.distance, cam.elevation, cam.azimuth = view["distance"], view["elevation"], view["azimuth"]
    data = mujoco.MjData(env.model)
    renderers: list[mujoco.Renderer] = []
    font = _font(max(9, size // 20))
    rows, cols = grid_shape(envs)

    episode_start = [0] * envs  # control step at which each env's current episode began
    n_resets = [0] * envs
    notice: list[tuple[int, str] | None] = [None] * envs  # (control step of the reset, text)
    resets, frame_text, strip, strip_times, errors = [], [], [], [], []
    for path in (out_png, out_mp4):
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
    writer = None
    partial = None if out_mp4 is None else out_mp4.with_name(f".{out_mp4.stem}.partial{out_mp4.suffix}")
    if partial is not None:  # written beside the target and moved there when complete: nothing half-made
        import imageio.v2 as imageio

        writer = imageio.get_writer(partial, fps=video_fps, codec="libx264", quality=None, macro_block_size=8,
                                    pixelformat="yuv420p", output_params=["-crf", str(crf), "-preset", "slow"])
    try:
        # each simulation's own model (randomized sizes, masses, as its reset drew them): its renderer draws it
        renderers += [_renderer(env, i, size) for i in range(envs)]
        td = env.reset()
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            for k in range(steps):
                err = None
                if estimator is not None:
                    est = estimator.estimate(td["policy"])
                    target = td["estimator_target"]
                    (sl, scale), = list(env.estimator_error_groups.values())[:1]
                    err = (scale * (est[:, sl] - target[:, sl]).norm(dim=-1)).tolist()
                    errors.append(float(np.mean(err)))
                if k % stride == 0:
                    markers = env.task.estimate_marker(env.state(), est) if estimator is not None else []
                    tiles, texts = [], []
                    for i, renderer in enumerate(renderers):
                        env.sim.get_data(i, data)
                        mujoco.mj_forward(renderer.model, data)
                        renderer.update_scene(data, camera=cam)
                        for mk in markers:
                            _add_marker(renderer.scene, mk.kind, mk.pos[i].double().numpy(),
                                        None if mk.mat is None else mk.mat[i].double().numpy(), mk.size,
                                        ESTIMATE_RGBA)
                        label = (f"env {i} | {k * env.dt:.2f} s | {n_resets[i]} reset"
                                 f"{'' if n_resets[i] == 1 else 's'}"
                                 + (f" | err {err[i]:.1f} {unit}" if err is not None and unit else ""))
                        shown = notice[i][1] if notice[i] and (k - notice[i][0]) * env.dt < NOTICE_S else None
                        texts += [label] + ([shown] if shown else [])
                        tiles.append(_draw_tile_text(renderer.render(), label, shown, font))
                    image = _grid(tiles, rows, cols)
                    frame_text.append(texts)
                    if writer is not None:
                        writer.append_data(image)
                    if k // stride in keep:
                        strip.append(image)
                        strip_times.append(k * env.dt)
                if policy is not None:
                    td = policy(td)
                elif actions == "random":
                    td = td.set("action", 0.5 * torch.randn(envs, env.action_dim, generator=gen))
                else:
                    td = td.set("action", torch.zeros(envs, env.action_dim))
                td, td_next = env.step_and_maybe_reset(td)
                done = td["next", "done"].reshape(-1)
                stats = env.pop_episode_stats()  # this step's finished episodes, in the order of their rows
                if done.any():
                    truncated = td["next", "truncated"].reshape(-1)
                    ended = [key for key in stats if key.startswith("ended_by/")]
                    for j, i in enumerate(done.nonzero().squeeze(-1).tolist()):
                        by = [key[len("ended_by/"):] for key in ended if float(stats[key][j]) > 0]
                        reason = ending_reason(by, bool(truncated[i]))
                        t_end = (k + 1) * env.dt
                        text = f"env {i}: {reason} at {t_end:.2f} s, reset"
                        resets.append({"env": i, "t_s": round(t_end, 4),
                                       "episode_s": round((k + 1 - episode_start[i]) * env.dt, 4),
                                       "reason": reason, "ended_by": by, "text": text})
                        n_resets[i] += 1
                        episode_start[i] = k + 1
                        notice[i] = (k + 1, text)
                        # a reset redraws the simulation's randomized fields: draw it from its new model
                        renderers[i].close()
                        renderers[i] = _renderer(env, i, size)
                td = td_next
        if writer is not None:
            writer.close()
            writer = None
        _save_strip(strip, [f"t = {t:.2f} s" for t in strip_times], out_png, wrap=envs > 1)
        if partial is not None:
            os.replace(partial, out_mp4)
    finally:
        for renderer in renderers:
            renderer.close()
        env.close()
        if writer is not None:
            writer.close()
        if partial is not None and partial.exists():
            partial.unlink()
    return {"png": out_png, "mp4": out_mp4, "steps": steps, "frames": len(frame_text), "fps": video_fps,
            "frame_shape": tuple(strip[0].shape), "resets": resets, "frame_text": frame_text,
            "strip_times": strip_times, "estimate_err": errors}


def _save_strip(images: list[np.ndarray], titles: list[str], out: Path, wrap: bool = False) -> None:
    """The strip: the images in a row, each titled (`wrap`: grid frames of several envs, in rows of up to 3)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h, w = images[0].shape[:2]
    rows = math.ceil(len(images) / 3) if wrap else 1
    cols = math.ceil(len(images) / rows)  # 4 frames: 2 x 2, 6: 2 x 3
    width = 3.4 if wrap else 2.6
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, rows * (width * h / w + 0.3)), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, image, title in zip(axes.ravel(), images, titles):
        ax.imshow(image)
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


# what the frame strip may be saved as (matplotlib's raster and vector formats a reader opens)
STRIP_SUFFIXES = (".png", ".jpg", ".jpeg", ".webp", ".pdf", ".svg")


def check_paths(out: Path, video: Path | None) -> None:
    """Refuse, in one line, an `out` that is not an image or a `video` that is not an MP4 (e.g. out=ep.mp4)."""
    if out.suffix.lower() not in STRIP_SUFFIXES:
        hint = (" (the video's path is video=PATH; its default is out's name with .mp4)"
                if out.suffix.lower() == ".mp4" else "")
        raise ConfigError(f"out={out}: the frame strip is an image, one of {', '.join(STRIP_SUFFIXES)}{hint}")
    if video is not None and video.suffix.lower() != ".mp4":
        raise ConfigError(f"video={video}: the video is written as MP4, its name ends in .mp4")


def _crf(text: str) -> int:
    """An argparse type: an x264 constant rate factor, an integer 0..51 (lower: better and larger)."""
    import argparse

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not 0 <= value <= 51:
        raise argparse.ArgumentTypeError(f"{text!r} must be in 0..51")
    return value


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    from blinddex import cli

    parser = cli.parser_of(
        "python -m blinddex.render", __doc__,
        cli.Key("run", None, "run directory (default: no policy, see actions)", type=Path, metavar="DIR"),
        cli.Key("task", "locomotion", "task when no run is given"),
        cli.Key("variant", None, "variant when no run is given (default: the task's first)"),
        cli.Key("actions", "zero", "actions when no run is given: zero (hold q_default) or random N(0, 0.5^2)",
                choices=("zero", "random")),
        cli.Key("seconds", 2.0, "video length in seconds; an episode that ends is reset and the video goes on",
                type=cli.positive(float), metavar="S"),
        cli.Key("envs", 1, "environments side by side, in a grid (4: 2 x 2)", type=cli.positive(int), metavar="N"),
        cli.Key("frames", 6, "frames in the PNG strip, spread over the whole video", type=cli.positive(int),
                metavar="N"),
        cli.Key("size", 360, "each tile's width and height in pixels", type=cli.positive(int), metavar="PX"),
        cli.Key("fps", None, "video frames per second, a divisor of the control rate (default: the control rate, "
                             "50)", type=cli.positive(float)),
        cli.Key("crf", 26, "x264 constant rate factor 0..51 (higher: smaller file, lower quality)", type=_crf),
        cli.Key("seed", 0, "environment seed (initial state, object placement)", type=cli.non_negative_int,
                metavar="N"),
        cli.Key("out", None, "PNG path (default: <run>/frames.png, else frames.png)", type=Path, metavar="PATH"),
        cli.Key("video", None, "MP4 path (default: the PNG's name with .mp4)", type=Path, metavar="PATH"))
    # a plain store_true switch: a BooleanOptionalAction named --no-video would read --no-video as false
    parser.add_argument("--no-video", dest="no_video", action="store_true", help="write the PNG strip only")
    args = parser.parse(argv)
    out = args.out or ((args.run / "frames.png") if args.run else Path("frames.png"))
    video = None if args.no_video else (args.video or out.with_suffix(".mp4"))
    check_paths(out, video)  # before minutes of rendering, not after
    check_gl("python -m blinddex.render")
    try:
        res = render_video(args.run, args.task, args.seconds, args.frames, out, video, args.size, args.actions,
                           args.variant, args.seed, args.envs, args.fps, args.crf)
    except BlindDexError:  # an unknown task or variant, an unreadable run, too short a video: its own one line
        raise
    except Exception as exc:  # noqa: BLE001  (no OpenGL context, a failing video writer: say which)
        print(f"error: could not render ({type(exc).__name__}: {' '.join(str(exc).split())})", file=sys.stderr)
        sys.exit(2)
    print(f"frames: {res['png']}")
    if res["mp4"]:
        print(f"video: {res['mp4']} ({res['frames']} frames at {res['fps']:g} fps, {res['steps']} steps, "
              f"{len(res['resets'])} resets, {res['mp4'].stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
