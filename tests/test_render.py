"""blinddex.render: the video lasts the requested time (episodes that end are reset, and the frames say so), several
environments in a grid, the strip spread over the whole video. One small render of random actions (the G1 falls
within about 1-2 s), shared by the tests; in-process."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from blinddex import render

SECONDS, ENVS, SIZE, FPS, FRAMES = 3.0, 4, 64, 2.5, 4
DT = 0.02  # the G1's control period (50 Hz)
STRIDE = round(1 / DT / FPS)  # control steps per video frame


def _opengl_or_skip() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    try:
        mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 8, 8).close()
    except Exception as exc:  # noqa: BLE001  (no OpenGL context on this machine: any error of the backend)
        pytest.skip(f"no OpenGL context here: {type(exc).__name__}: {exc}")


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    """4 envs x 3 s of random actions: the render's result, and its PNG and MP4 paths."""
    _opengl_or_skip()
    out = tmp_path_factory.mktemp("render")
    res = render.render_video(None, "locomotion", SECONDS, FRAMES, out / "frames.png", out / "frames.mp4",
                              size=SIZE, actions="random", seed=0, envs=ENVS, fps=FPS)
    return res, out


def test_the_video_lasts_the_requested_time_through_resets(grid):
    import imageio.v2 as imageio

    res, out = grid
    steps = round(SECONDS / DT)
    assert res["steps"] == steps and res["fps"] == pytest.approx(FPS)
    assert res["frames"] == math.ceil(steps / STRIDE) == len(res["frame_text"])
    with imageio.get_reader(out / "frames.mp4") as reader:
        assert reader.count_frames() == res["frames"]
    assert not list(out.glob(".*partial*"))  # the video was written beside its target and moved there
    # episodes ended (falls) and the video went on past them
    resets = res["resets"]
    assert resets and any(r["reason"] == "fell" and "fall" in r["ended_by"] for r in resets), resets
    assert all(0 < r["t_s"] <= SECONDS for r in resets)
    for env in range(ENVS):  # each env's episodes follow one another: each ends one episode length after the last
        ends = [0.0] + [r["t_s"] for r in resets if r["env"] == env]
        lengths = [r["episode_s"] for r in resets if r["env"] == env]
        assert np.allclose(np.diff(ends), lengths, atol=1e-6), (env, ends, lengths)
    # the frames after a reset say so, and count it
    for r in resets:
        first = math.ceil(round(r["t_s"] / DT) / STRIDE)  # the first video frame drawn after the reset
        if first < res["frames"]:
            assert r["text"] == f"env {r['env']}: {r['reason']} at {r['t_s']:.2f} s, reset"
            assert r["text"] in res["frame_text"][first], (r, res["frame_text"][first])
    last = res["frame_text"][-1]
    for env in range(ENVS):
        n = sum(r["env"] == env for r in resets if round(r["t_s"] / DT) <= (res["frames"] - 1) * STRIDE)
        label = next(t for t in last if t.startswith(f"env {env} |"))
        assert label.endswith(f"| {n} reset{'' if n == 1 else 's'}"), (label, n)
        assert f"| {(res['frames'] - 1) * STRIDE * DT:.2f} s |" in label


def test_several_envs_make_one_grid_frame(grid):
    import imageio.v2 as imageio

    res, out = grid
    assert res["frame_shape"] == (2 * SIZE, 2 * SIZE, 3)
    with imageio.get_reader(out / "frames.mp4") as reader:
        assert reader.get_data(0).shape == (2 * SIZE, 2 * SIZE, 3)
    assert (out / "frames.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [t.split(" |")[0] for t in res["frame_text"][0]] == [f"env {i}" for i in range(ENVS)]


def test_the_strip_spreads_its_frames_over_the_whole_video(grid):
    res, _ = grid
    times = res["strip_times"]
    last_frame_t = (res["frames"] - 1) * STRIDE * DT
    assert len(times) == FRAMES and times[0] == 0.0 and times[-1] == pytest.approx(last_frame_t)
    assert last_frame_t >= SECONDS - STRIDE * DT - 1e-9  # the last video frame is the video's end
    gaps = np.diff(times)
    assert gaps.max() - gaps.min() <= STRIDE * DT + 1e-9  # evenly, to one video frame


def test_the_notice_names_the_termination_term():
    assert render.ending_reason(["fall", "body_floor_contact"], False) == "fell"
    assert render.ending_reason(["illegal_ground_contact"], False) == "illegal ground contact"
    assert render.ending_reason(["diverged"], False) == "simulation diverged"
    assert render.ending_reason([], True) == "timed out"
    assert [render.grid_shape(n) for n in (1, 2, 3, 4, 6, 9)] == [(1, 1), (1, 2), (2, 2), (2, 2), (2, 3), (3, 3)]


def test_both_argument_styles_reach_the_renderer(monkeypatch, tmp_path, capsys):
    calls = []

    def fake(*args):
        calls.append(args)
        return {"png": args[4], "mp4": None}

    monkeypatch.setattr(render, "render_video", fake)
    render.main(["run=R", "seconds=6", "envs=4", "fps=25", "no_video=true"])
    render.main(["--run", "R", "--seconds", "6", "--envs", "4", "--fps", "25", "--no-video"])
    assert calls[0] == calls[1]
    run, _, seconds, _, png, mp4, *_, envs, fps, _ = calls[0]
    assert (str(run), seconds, envs, fps, mp4, str(png)) == ("R", 6.0, 4, 25.0, None, os.path.join("R", "frames.png"))
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        render.main(["envs=0"])
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and len(err) == 1 and "--envs" in err[0] and "must be > 0" in err[0]
    assert len(calls) == 2


@pytest.mark.parametrize("args, says", [
    (["out=ep.mp4"], "out=ep.mp4: the frame strip is an image, one of .png"),
    (["out=ep.txt"], "out=ep.txt: the frame strip is an image"),
    (["out=ep.png", "video=ep.gif"], "video=ep.gif: the video is written as MP4"),
])
def test_a_wrong_file_kind_is_refused_before_rendering(monkeypatch, tmp_path, capsys, args, says):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(render, "render_video", lambda *a: pytest.fail("rendered despite a bad path"))
    with pytest.raises(SystemExit) as exc:
        render.main(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and len(err) == 1 and says in err[0]
    assert list(tmp_path.iterdir()) == []
    if args == ["out=ep.mp4"]:
        assert "video=PATH" in err[0]
