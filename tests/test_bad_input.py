"""Bad input ends in one line and exit status 2 before anything is written, in every entry point (issue 37, items
5-9): values the schemas' declared ranges refuse, files a command reads that are broken, outputs that cannot be
written, and the train command line as Hydra reads it (its sweep forms, quoted and non-ASCII values).

Every refusal runs in this process (`conftest.call`); the one real multirun trains two smoke jobs of 1 iteration.
"""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from conftest import assert_clean_error, call

from blinddex.errors import ConfigError

T = ("blinddex.train", "scale=smoke", "logger=none", "runs_root={root}/runs")


def _listing(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory, smoke_runs) -> Path:
    """A directory of inputs to refuse: copies of a smoke run with a broken metrics.jsonl, config.yaml or
    deploy.yaml, a plain file, a non-XML robot model and a sweep file with a pair its task does not support."""
    import shutil

    root = tmp_path_factory.mktemp("bad_files")
    run = smoke_runs("locomotion", "imu_pe")

    def copy(name: str) -> Path:
        shutil.copytree(run, root / name, ignore=shutil.ignore_patterns(".lock"))
        return root / name

    copy("latin1").joinpath("metrics.jsonl").write_bytes(b'{"iteration": 1, "frames": 8, "note": "\xe9"}\n' * 2)
    copy("list").joinpath("metrics.jsonl").write_text("[1, 2]\n[1, 2]\n")
    copy("noframes").joinpath("metrics.jsonl").write_text('{"iteration": 1}\n{"iteration": 2}\n')
    copy("bincfg").joinpath("config.yaml").write_bytes(b"\x00\xff\xfe\x01 binary")
    corrupt = copy("corrupt_deploy") / "export"
    corrupt.mkdir()
    (corrupt / "deploy.yaml").write_text("contract: [unclosed\n")
    deploy = copy("exported") / "export"
    deploy.mkdir()
    (deploy / "deploy.yaml").write_text("variant: imu_pe\ncontract: {}\n")
    (root / "a_file").write_text("not a directory")
    (root / "robot.xml").write_text("this is not XML\n")
    (root / "sweep_pair.yaml").write_text("task: football\nseeds: 0\nstages:\n  - variants: [imu_pe]\n")
    return root


NO_GPU = pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a CUDA GPU")
BAD = [  # (command, fragments of the one error line); {root}: the fixture's directory, also the working directory
    # item 5: values that trained
    ((*T, "+task.rewards.alive.wieght=1"), ["task.rewards.alive has no parameter 'wieght'", "takes weight"]),
    ((*T, "task.episode_s=0"), ["task.episode_s=0", "at least 10 control steps", ">= 0.2"]),
    ((*T, "task.episode_s=0.05"), ["task.episode_s=0.05", ">= 0.2"]),
    ((*T, "algo.schedule=nosuch"), ["algo.schedule=nosuch", "one of adaptive, fixed"]),
    ((*T, "algo.init_noise_std=-1"), ["algo.init_noise_std=-1", "> 0"]),
    ((*T, "algo.lam=5"), ["algo.lam=5", "[0, 1]"]),
    ((*T, "robot.action_scale=-0.25"), ["robot.action_scale=-0.25", "> 0"]),
    ((*T, "algo.actor_hidden=[0]"), ["algo.actor_hidden=[0]", ">= 1"]),
    ((*T, "algo.actor_hidden=[]"), ["algo.actor_hidden=[]", "at least 1 item"]),
    ((*T, "robot.option.timestep=-0.01"), ["robot.option.timestep=-0.01", "> 0"]),
    ((*T, "robot.max_qvel=-1"), ["robot.max_qvel=-1", "> 0"]),
    (("blinddex.play", "{root}/exported", "seed=-1"), ["--seed", "'-1' must be >= 0"]),
    (("blinddex.bench", "--threads", "-1"), ["--threads", "'-1' must be >= 0"]),
    # item 6: values that gave a traceback
    ((*T, "algo.lr=-1"), ["algo.lr=-1", ">= 0"]),
    ((*T, "algo.desired_kl=-1"), ["algo.desired_kl=-1", "> 0"]),
    ((*T, "+robot.option.foo=1"), ["robot.option has no key 'foo'", "timestep"]),
    ((*T, "robot.option.timestep=abc"), ["robot.option.timestep=abc", "a number"]),
    ((*T, "robot.option.integrator=bogus"), ["robot.option.integrator=bogus", "implicitfast"]),
    ((*T, "robot.decimation=0"), ["robot.decimation=0", ">= 1"]),
    ((*T, "algo.num_minibatches=1000"), ["algo.num_minibatches=1000", "samples", "[1, "]),
    pytest.param((*T, "env.backend=warp", "env.warp.device=cuda"), ["env.warp.device=cuda", "no CUDA GPU"],
                 marks=NO_GPU),
    ((*T, "env.warp.device=tpu"), ["env.warp.device=tpu", "cpu, cuda, cuda:N"]),
    (("blinddex.plot", "{root}/latin1"), ["metrics.jsonl is not UTF-8"]),
    (("blinddex.plot", "{root}/list"), ["line 1 of", "is a JSON list"]),
    (("blinddex.plot", "{root}/noframes"), ["line 1 of", "no integer 'frames'"]),
    (("blinddex.plot", "{root}/bincfg"), ["config.yaml is not valid YAML"]),
    (("blinddex.plot", "{root}/exported", "out={root}/a_file/x.png"), ["out=", "a_file is a file"]),
    (("blinddex.export", "run={root}/exported", "out={root}/a_file"), ["out=", "is a file"]),
    (("blinddex.play", "{root}/corrupt_deploy"), ["deploy.yaml is corrupt", "export the run again"]),
    (("blinddex.play", "{root}/exported", "video=/nonexistent/x.mp4"), ["video=/nonexistent/x.mp4", "does not exist"]),
    (("blinddex.bench", "--envs", "0"), ["--envs", "must be > 0"]),
    (("blinddex.bench", "--reps", "0"), ["--reps", "must be > 0"]),
    (("blinddex.bench", "--device", "tpu"), ["device=tpu is not allowed"]),
    (("blinddex.bench", "--out", "/nonexistent/b.json"), ["out=/nonexistent/b.json", "does not exist"]),
    # item 8: leftovers
    ((*T, "-m", "seed=0,1", "run_dir={root}/grid"), ["run_dir names one run", "runs_root"]),
    ((*T, "robot.mjcf={root}/robot.xml"), ["could not load robot MJCF", "robot.xml"]),
    (("blinddex.sweep", "{root}/sweep_pair.yaml", "--dry-run"), ["sweep_pair.yaml", "does not support variant "
                                                                                   "'imu_pe'"]),
    (("blinddex.evaluate", "runs/x"), ["'runs/x' is not an override", "run=runs/x"]),
    ((*T, "football"), ["'football' is not an override", "task=football"]),
    # item 9: the one sweep form Hydra's basic sweeper refuses
    ((*T, "-m", "seed=interval(0,1)"), ["does not support sweep type INTERVAL_SWEEP", "range("]),
    ((*T, "-m", "variant=glob(nosuch*)"), ["matches nothing", "imu_pe"]),
]


def _case_id(case) -> str:
    command = case.values[0] if hasattr(case, "values") else case[0]  # a pytest.param, or a plain pair
    return " ".join(command[1:])


@pytest.mark.parametrize("command,fragments", BAD, ids=[_case_id(b) for b in BAD])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(bad_files, command, fragments):
    root = bad_files
    before = _listing(root)
    proc = call(*(c.format(root=root) for c in command), cwd=root)
    assert_clean_error(proc, *fragments)
    assert proc.returncode == 2, proc.stderr
    assert _listing(root) == before  # no run directory, no multirun.yaml, no MUJOCO_LOG.TXT, no output file


def test_a_read_only_run_is_refused_before_plot_and_export_work(bad_files, monkeypatch):
    """(The tests run as root, whom a mode of 0o555 does not stop: the directory is made read-only to
    os.access, which the check asks.)"""
    run = bad_files / "exported"
    real = os.access
    def access(path, mode, **kw):
        return False if Path(path) == run or run in Path(path).parents else real(path, mode, **kw)

    monkeypatch.setattr(os, "access", access)
    before = _listing(bad_files)
    assert_clean_error(call("blinddex.plot", str(run), cwd=bad_files), f"out={run}/learning_curve.png",
                       "read-only")
    assert_clean_error(call("blinddex.export", f"run={run}", cwd=bad_files), "out=", "read-only")
    assert _listing(bad_files) == before


def test_legal_values_still_pass_the_checks():
    """An optional term parameter added with '+' and values at the edges of their ranges are allowed."""
    from conftest import compose_train

    from blinddex.config import validated

    validated(compose_train("task=football", "variant=blind_nose", "+task.rewards.foot_above_ball.kernel=linear"))
    validated(compose_train("algo.lam=1", "algo.gamma=0", "algo.lr=0", "task.episode_s=0.2", "algo.schedule=fixed",
                            "robot.option.integrator=euler", "algo.init_noise_std={legs: 0.5, waist: 0.3, arms: 1}"))


# ---------------------------------------------------------------------------- Hydra's sweep grammar (item 9)
def _jobs(*argv: str) -> list[list[str]]:
    """The job list the pre-check composes, for these overrides (flags first, quoting and ranges applied)."""
    from blinddex.config.overrides import expand_ranges, flags_first, job_overrides, quote_non_ascii

    return job_overrides(expand_ranges([quote_non_ascii(a) for a in flags_first(list(argv))]))


@pytest.mark.parametrize("argv,jobs", [
    (("-m", "seed=range(0,2)"), [["seed=0"], ["seed=1"]]),
    (("seed=range(0,4,2)", "--multirun"), [["seed=0"], ["seed=2"]]),
    (("-m", "seed=range(3)"), [["seed=0"], ["seed=1"], ["seed=2"]]),
    (("-m", "seed=choice(0,3)"), [["seed=0"], ["seed=3"]]),
    (("-m", "seed=sort(3,1)"), [["seed=1"], ["seed=3"]]),
    (("-m", "variant=glob(noimu_*)"), [["variant=noimu_nope"], ["variant=noimu_pe"]]),
    (("-m", "seed=0,1", "algo.lr=1e-4,2e-4"), [["seed=0", "algo.lr=0.0001"], ["seed=1", "algo.lr=0.0001"],
                                               ["seed=0", "algo.lr=0.0002"]]),
    (("-m", "runs_root='a,b'"), [["runs_root='a,b'"]]),  # a quoted comma does not split
    (("-m", "algo.actor_hidden=[8,8],[16]"), [["algo.actor_hidden=[8,8]"], ["algo.actor_hidden=[16]"]]),
    (("-m", "seed=0-2"), [["seed=0"], ["seed=1"], ["seed=2"]]),  # the project's own range form
    (("-m", "seed=1,4-5"), [["seed=1"], ["seed=4"], ["seed=5"]]),
    (("seed=range(0,2)",), [["seed=range(0,2)"]]),  # no multirun: composed as written, which Hydra refuses
    (("-m", "runs_root=r/ünï,r/b"), [["runs_root='r/ünï'"], ["runs_root=r/b"]]),
])
def test_the_precheck_expands_every_hydra_sweep_form(argv, jobs):
    assert _jobs(*argv) == jobs


def test_flags_go_first_except_a_bare_info_whose_value_is_optional():
    from blinddex.config.overrides import flags_first

    assert flags_first(["seed=0,1", "-m"]) == ["-m", "seed=0,1"]
    assert flags_first(["task=football", "--info"]) == ["task=football", "--info"]  # not `--info task=football`
    assert flags_first(["task=football", "--info", "defaults"]) == ["--info", "defaults", "task=football"]
    assert flags_first(["--cfg", "job", "seed=1"]) == ["--cfg", "job", "seed=1"]


def test_a_sweep_without_multirun_and_an_unquoted_non_ascii_value_as_hydra_reads_them(tmp_path):
    proc = call(*(a.format(root=tmp_path) for a in T), "seed=range(0,2)", cwd=tmp_path)
    assert_clean_error(proc, "requires --multirun")
    from blinddex.config.overrides import compose_config, prepare_argv

    argv = prepare_argv([f"runs_root={tmp_path}/ünï", "scale=smoke", "logger=none"], "train")
    assert compose_config("train", argv)["runs_root"] == f"{tmp_path}/ünï"
    assert not (tmp_path / "runs").exists() and not (tmp_path / "ünï").exists()


def test_a_real_multirun_of_two_smoke_jobs_with_hydra_range_and_a_non_ascii_root(tmp_path):
    root = tmp_path / "grille_ünï"
    proc = call("blinddex.train", "task=football", "variant=blind_nose", "seed=range(0,2)", "scale=smoke",
                "logger=none", "train.iterations=1", "eval.enabled=false", f"runs_root={root}", "--multirun",
                cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for seed in (0, 1):
        assert (root / "football" / "blind_nose" / f"seed{seed}" / "checkpoint.pt").is_file()
    assert not (tmp_path / "runs").exists()


# ---------------------------------------------------------------------------- encodings and OpenGL (items 7, 8)
def test_plot_table_on_an_ascii_stream_spells_symbols_in_ascii(smoke_runs, monkeypatch):
    from blinddex import cli, plot

    assert cli.printable("5 ± 1 – x", io.TextIOWrapper(io.BytesIO(), encoding="ascii")) == "5 +- 1 - x"
    stream = io.TextIOWrapper(io.BytesIO(), encoding="ascii")
    monkeypatch.setattr(plot, "curve_table", lambda *a, **k: "| survival |\n| 92.6 ± 0.4 – ü |")
    monkeypatch.setattr(sys, "stdout", stream)
    plot.main([str(smoke_runs("locomotion", "imu_pe")), "--table"])
    stream.flush()
    assert "92.6 +- 0.4 - ?" in stream.buffer.getvalue().decode("ascii")


def test_an_unknown_mujoco_gl_does_not_stop_the_simulation_only_rendering(monkeypatch):
    code = ("import os, blinddex.config, mujoco; m = mujoco.MjModel.from_xml_string('<mujoco/>'); "
            "print(os.environ['MUJOCO_GL'], os.environ['BLINDDEX_INVALID_MUJOCO_GL'])")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "MUJOCO_GL": "bogus"})
    assert proc.returncode == 0 and proc.stdout.split() == ["disable", "bogus"], proc.stderr
    from blinddex.render import check_gl

    monkeypatch.setenv("BLINDDEX_INVALID_MUJOCO_GL", "bogus")
    with pytest.raises(ConfigError, match="MUJOCO_GL=bogus names no platform"):
        check_gl("play video=")
