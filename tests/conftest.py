"""Shared fixtures: composed configs and tiny environments."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

# MuJoCo picks its OpenGL platform when it is first imported: choose headless EGL before any test imports it, so
# that the in-process render tests (tests/test_render.py) can make a context whatever test ran first
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402
import torch  # noqa: E402
from tensordict import TensorDict
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from blinddex.config import CONF_DIR, register_schemas

sys.path.insert(0, str(Path(__file__).parent))  # tiny_env

WALKING_VARIANTS = ("imu_pe", "noimu_pe", "noimu_nope")


def load_script(path: Path, name: str | None = None):
    """A file that is not in a package (scripts/*.py, deploy/*.py) imported as a module."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name or path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def compose_train(*overrides: str) -> dict:
    """The train config composed as the CLI would, resolved to plain containers."""
    register_schemas()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="train", overrides=["scale=smoke", "logger=none", *overrides])
    return OmegaConf.to_container(cfg, resolve=True)


def _env_factory(task: str, default_variant: str, default_noise: bool, default_dr: bool):
    """A fixture body: builds small envs of `task` (noise / randomization switchable), closes them after."""
    from blinddex.envs import make_env

    envs = []

    def _make(variant: str = default_variant, num_envs: int = 4, seed: int = 0, noise: bool = default_noise,
              dr: bool = default_dr, **task_overrides):
        cfg = compose_train(f"task={task}", f"variant={variant}")
        if not noise:
            cfg["task"]["noise"] = {}
        if not dr:
            cfg["task"]["domain_randomization"] = {}
        if not task_overrides.pop("push", True):  # walking: push=False switches the push event off
            cfg["task"]["events"]["push"] = None
        cfg["task"].update(task_overrides)
        env = make_env(cfg, num_envs=num_envs, seed=seed, nthread=1)
        envs.append(env)
        return env

    return _make, envs


@pytest.fixture
def make_walking_env():
    """Factory: a small locomotion env; `noise=False`, `dr=False`, `push=False` switch those off."""
    make, envs = _env_factory("locomotion", "imu_pe", True, True)
    yield make
    for env in envs:
        env.close()


@pytest.fixture
def make_football_env():
    """Factory: a small football env, without noise and robot randomization unless asked."""
    make, envs = _env_factory("football", "blind_nose", False, False)
    yield make
    for env in envs:
        env.close()


@pytest.fixture(autouse=True, scope="session")
def _mujoco_log_outside_the_repo(tmp_path_factory):
    """In-process envs that diverge (on purpose) log to a temporary file, not MUJOCO_LOG.TXT in the checkout."""
    from blinddex.runs import mujoco_log

    with mujoco_log(tmp_path_factory.mktemp("mujoco") / "mujoco.log"):
        yield


# ---------------------------------------------------------------------------- shared helpers
REPO = Path(__file__).resolve().parents[1]


class SmokeRuns:
    """Smoke runs (scale=smoke, seed 0, logger none, the final evaluation of 8 episodes) trained once per test
    run, in this process, the first time a test asks for one: `smoke_runs(task, variant, *overrides)` is its run
    directory. They are shared: a test that changes anything copies the run first (`copy`)."""

    def __init__(self, root: Path):
        self.root = root
        self.runs: dict[tuple[str, ...], Path] = {}

    def __call__(self, task: str, variant: str, *overrides: str) -> Path:
        key = (task, variant, *overrides)
        if key not in self.runs:
            # runs with the default settings share a root, as `runs_root` would: a student finds its teacher
            runs_root = self.root / ("default" if not overrides else f"variant{len(self.runs)}")
            cfg = compose_train(f"task={task}", f"variant={variant}", "seed=0", f"runs_root={runs_root}", *overrides)
            teacher = cfg["variant"].get("teacher_variant")
            if teacher and not overrides:
                self(task, teacher)
            self.runs[key] = train_here(cfg)
        return self.runs[key]

    @staticmethod
    def copy(run_dir: Path, dest: Path) -> Path:
        """A private copy of a shared run, to change."""
        import shutil

        shutil.copytree(run_dir, dest)
        return dest


def train_here(cfg: dict) -> Path:
    """`python -m blinddex.train` of a composed config, in this process (validated as the CLI validates it); the
    run directory. INFO records reach train.log as under the CLI (whose Hydra logging sets the root level)."""
    import logging

    from blinddex.config import validated
    from blinddex.runner import Runner

    root, threads = logging.getLogger(), torch.get_num_threads()
    level = root.level
    root.setLevel(logging.INFO)
    try:
        Runner(validated(cfg)).run()
    finally:
        root.setLevel(level)
        torch.set_num_threads(threads)  # train.torch_threads applies to the run only
    return Path(cfg["run_dir"])


@pytest.fixture(scope="session")
def smoke_runs(tmp_path_factory) -> SmokeRuns:
    """The session's shared smoke runs (`SmokeRuns`)."""
    return SmokeRuns(tmp_path_factory.mktemp("smoke_runs"))


def run(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    """`python -m <args>` as a user runs it: a fresh interpreter (its start-up, its exit status)."""
    env = {**os.environ, "WANDB_SILENT": "true", "HYDRA_FULL_ERROR": "0"}
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)


def call(module: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    """`python -m <module> <args>` in this process: the module's `main()` with `sys.argv` set as the interpreter
    sets it, in `cwd`; what it prints and its exit status (SystemExit, 0 on return) come back as `run`'s do.
    Saves the interpreter start (torch, torchrl, Hydra imported once per test run): the tests of refusals and of
    short commands use it; `run` keeps the real start-up for one command of each kind."""
    import contextlib
    import importlib
    import io
    import logging

    import torch
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig

    out, err = io.StringIO(), io.StringIO()
    root = logging.getLogger()
    handlers, level, threads, argv, here = list(root.handlers), root.level, torch.get_num_threads(), sys.argv, os.getcwd()
    code = 0
    try:
        os.chdir(cwd)
        sys.argv = [f"{module.replace('.', '/')}.py", *args]
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                importlib.import_module(module).main()
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
                if not isinstance(exc.code, (int, type(None))):
                    print(exc.code, file=sys.stderr)
            finally:
                sys.stdout.flush()
    finally:
        os.chdir(here)
        sys.argv = argv
        for h in [h for h in root.handlers if h not in handlers]:  # what Hydra's job logging added
            root.removeHandler(h)
        for h in handlers:
            if h not in root.handlers:
                root.addHandler(h)
        root.setLevel(level)
        torch.set_num_threads(threads)
        GlobalHydra.instance().clear()
        HydraConfig.instance().cfg = None
    return subprocess.CompletedProcess([module, *args], code, out.getvalue(), err.getvalue())


def assert_clean_error(proc: subprocess.CompletedProcess, *fragments: str) -> None:
    """Non-zero exit, no traceback, one line on stderr containing every fragment."""
    assert proc.returncode != 0, proc.stdout
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = [line for line in proc.stderr.strip().splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    for fragment in fragments:
        assert fragment in lines[0], proc.stderr


TINY = dict(
    normalizer_eps=1e-2, actor_hidden=[64, 64], critic_hidden=[64, 64], init_noise_std=1.0, gamma=0.99, lam=0.95,
    clip=0.2, entropy_coef=0.001, value_coef=1.0, lr=3e-4, desired_kl=0.01, schedule="adaptive", num_epochs=5,
    num_minibatches=4, max_grad_norm=1.0,
)


def fake_batch(nets, n=32, seed=0):
    """A fake collected batch [n, 1] with actor outputs, a log-prob and rewards."""
    g = torch.Generator().manual_seed(seed)
    td = TensorDict(
        {"policy": torch.randn(n, 1, 3, generator=g), "critic": torch.randn(n, 1, 4, generator=g)}, batch_size=[n, 1]
    )
    with torch.no_grad():
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        with set_exploration_type(ExplorationType.RANDOM):
            nets.actor(td)
    nxt = TensorDict({
        "policy": torch.randn(n, 1, 3, generator=g), "critic": torch.randn(n, 1, 4, generator=g),
        "reward": torch.randn(n, 1, 1, generator=g), "done": torch.zeros(n, 1, 1, dtype=torch.bool),
        "terminated": torch.zeros(n, 1, 1, dtype=torch.bool),
    }, batch_size=[n, 1])
    td["next"] = nxt
    return td


@pytest.fixture
def make_skateboard_env():
    """Factory: a small skateboard env, without noise and robot randomization unless asked."""
    make, envs = _env_factory("skateboard", "blind_nose", False, False)
    yield make
    for env in envs:
        env.close()


@pytest.fixture
def make_suitcase_env():
    """Factory: a small suitcase env, without noise and robot randomization unless asked."""
    make, envs = _env_factory("suitcase", "blind_nose", False, False)
    yield make
    for env in envs:
        env.close()
