"""Throughput and memory benchmark: how close the pipeline runs to MuJoCo's own stepping.

    python -m blinddex.bench                 # default settings (the README's numbers)
    python -m blinddex.bench --quick         # ~1 minute smoke version
    python -m blinddex.bench --envs 1024 --threads 2 --reps 5 --out bench.json
    python -m blinddex.bench --backend warp --warp-device cuda     # MuJoCo Warp physics (same keys)
    python -m blinddex.bench --backend warp --quick --paper-envs 0 # on Warp's CPU device: a functional check
    python -m blinddex.bench quick=true envs=64 out=b.json         # the same keys as key=value; --help lists them

With `--backend warp` every blinddex figure steps MuJoCo Warp on `--warp-device` (the raw figures its bare
`step` loop); the TorchRL MujocoEnv baseline stays MuJoCo's C engine, and `thread_scaling` is meaningless
(MuJoCo Warp does not use `--threads`).

Every number is measured in this process and run, on the walking scene, from standing states: each timed
window starts at the standing keyframe and lasts `--window` control steps (0.5 s by default, before a robot
under small random actions falls; a fallen robot steps about twice as fast). Reported values are medians
over repetitions. Ratios compare measurements taken back to back on the same machine.

- `raw_steps_per_s`: bare `Batch.step` loops on the env's own Batch (its per-env randomized masses, friction
  and gains, its threads), from the task's initial states, with the same random PD targets the benchmark
  policy sends: the same physics as the env, without anything of blinddex or TorchRL. The targets differ
  from step to step, so this is slower than stepping constant targets from the exact keyframe, which is
  reported too (`raw_const_ctrl_steps_per_s`): small random targets make the contacts change every step.
- Pushes and domain randomization are off, so that every pipeline steps one identical model.
- `vs_torchrl_mujocoenv`: TorchRL's `MujocoEnv(backend="mujoco")` on the same scene (our compiled MJCF),
  started at the same keyframe, with the same action mapping and policy, at its best worker count.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from blinddex import cli
from blinddex.errors import ConfigError, exit_on_user_error

ACTION_STD = 0.1  # the benchmark's random policy: a ~ N(0, 0.1^2) keeps the robot near standing


def _walking_cfg(backend: str = "batch", warp_device: str = "cpu") -> dict[str, Any]:
    """The composed walking train config (paper scale), with the physics backend of the benchmark."""
    from blinddex.config import CONF_DIR, register_schemas
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    register_schemas()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = OmegaConf.to_container(compose("train", ["task=locomotion", "logger=none"]), resolve=True)
    cfg["env"]["backend"], cfg["env"]["warp"]["device"] = backend, warp_device
    return cfg


def _bench_cfg(window: int, backend: str = "batch", warp_device: str = "cpu") -> dict[str, Any]:
    cfg = _walking_cfg(backend, warp_device)
    # episodes of exactly one window: the Collector's auto-reset returns every robot to standing
    cfg["task"]["episode_s"] = window * 0.02
    cfg["task"]["events"]["push"] = None
    # one model for all pipelines: TorchRL's MujocoEnv has no per-env randomization (it costs ~15 % of the
    # physics here, lower friction and heavier links make contacts harder to solve)
    cfg["task"]["domain_randomization"] = {}
    return cfg


Runner = Callable[[], float]  # one timed window -> control steps per second


def interleaved_medians(runners: dict[str, Runner], reps: int) -> dict[str, float]:
    """Median rate of each runner over `reps` rounds; every round runs all runners back to back, so load
    from other processes on a shared machine hits every measurement of a ratio alike. One warm-up each."""
    for once in runners.values():
        once()
    samples: dict[str, list[float]] = {k: [] for k in runners}
    for _ in range(reps):
        for key, once in runners.items():
            samples[key].append(once())
    return {k: statistics.median(v) for k, v in samples.items()}


def raw_runner(model, keyframe: int, q_default: np.ndarray, n: int, threads: int, window: int,
               decimation: int = 4, backend: str = "batch", warp_cfg: dict | None = None) -> Runner:
    """Bare stepping of the backend (`mujoco.batch` or MuJoCo Warp) from the keyframe with constant PD targets."""
    from blinddex.envs.backends import make_backend

    sim = make_backend(backend, model, n, threads, warp_cfg)
    ctrl, everyone = sim.view("ctrl"), np.arange(n)

    def once() -> float:
        sim.reset(everyone, keyframe)
        ctrl[:] = torch.as_tensor(q_default, dtype=torch.float64)
        sim.forward()
        t = time.perf_counter()
        for _ in range(window):
            sim.step(decimation)
        return n * window / (time.perf_counter() - t)

    return once


def raw_same_workload_runner(env, window: int) -> Runner:
    """Bare stepping of the env's own Batch (its model fields and threads) from the task's initial states,
    with the benchmark policy's random PD targets q_default + 0.25 a, a ~ N(0, ACTION_STD^2): the physics
    the Collector-driven env does, without blinddex or TorchRL around it."""
    n = env.num_envs
    ctrl = env.sim.view("ctrl")
    q_default = env.q_default.double()
    rng = np.random.default_rng(0)

    def once() -> float:
        env._reset_rows(torch.arange(n))
        t = time.perf_counter()
        for _ in range(window):
            noise = torch.from_numpy(rng.standard_normal((n, len(q_default))))
            ctrl[:] = q_default + env.action_scale * ACTION_STD * noise
            env.sim.step(env.decimation)
        return n * window / (time.perf_counter() - t)

    return once


class _GaussianPolicy(torch.nn.Module):
    def __init__(self, dim: int, std: float):
        super().__init__()
        self.dim, self.std = dim, std

    def forward(self, policy: torch.Tensor) -> torch.Tensor:
        return self.std * torch.randn(policy.shape[:-1] + (self.dim,))


def env_runner(cfg: dict[str, Any], n: int, threads: int, window: int):
    """The blinddex env driven by TorchRL's Collector with the random Gaussian policy; returns
    (runner, env, close). Each window is one Collector batch of n x window frames."""
    from tensordict.nn import TensorDictModule
    from torchrl.collectors import Collector

    from blinddex.envs import make_env

    env = make_env(cfg, num_envs=n, seed=0, nthread=threads)
    policy = TensorDictModule(_GaussianPolicy(env.action_dim, ACTION_STD), in_keys=["policy"], out_keys=["action"])
    collector = Collector(env, policy, frames_per_batch=n * window, total_frames=-1,
                          auto_register_policy_transforms=False)
    it = iter(collector)

    def once() -> float:
        t = time.perf_counter()
        batch = next(it)
        return batch.numel() / (time.perf_counter() - t)

    return once, env, collector.shutdown


def torchrl_runner(xml_path: str, key_qpos: torch.Tensor, q_default: torch.Tensor, n: int, window: int,
                   workers: int):
    """TorchRL's MujocoEnv(backend="mujoco") on the same scene: single simulations, `workers` processes
    (ParallelEnv) each looping over n / workers of them; returns (runner, close)."""
    from torchrl.envs import ParallelEnv
    from torchrl.envs.custom.mujoco.base import MujocoEnv

    class G1MujocoEnv(MujocoEnv):
        """The G1 scene as a TorchRL MujocoEnv: keyframe start, q_des = q_default + 0.25 a (as blinddex)."""

        FRAME_SKIP = 4
        RESET_NOISE_SCALE = 0.0

        def _sample_initial_state(self, k, tensordict=None):
            return key_qpos.expand(k, -1).clone(), torch.zeros(k, self._backend.nv)

        def _prepare_ctrl(self, action):
            return q_default + 0.25 * action

        def _compute_reward(self, *args, **kwargs):
            return torch.zeros(self.batch_size + (1,))

        def _compute_done(self, *args, **kwargs):
            return torch.zeros(self.batch_size + (1,), dtype=torch.bool)

    def make(k: int):
        return functools.partial(G1MujocoEnv, xml_path=xml_path, patch_xml=False, backend="mujoco", num_envs=k,
                                 parallel=False, max_episode_steps=window)

    env = make(n)() if workers == 1 else ParallelEnv(workers, make(n // workers))
    env.reset()

    def once() -> float:
        td = env.reset()
        t = time.perf_counter()
        for _ in range(window):
            td["action"] = ACTION_STD * torch.randn(env.action_spec.shape)
            td = env.step(td)["next"].clone()
        return n * window / (time.perf_counter() - t)

    return once, env.close


def _peak_rss_gib_subprocess(n: int, threads: int, steps: int, backend: str = "batch",
                             warp_device: str = "cpu") -> float:
    """Peak resident memory (GiB) of a fresh process that builds the env with n envs and steps it."""
    code = (
        "import resource, torch\n"
        "from blinddex.bench import _bench_cfg\n"
        "from blinddex.envs import make_env\n"
        "from tensordict import TensorDict\n"
        f"env = make_env(_bench_cfg(25, {backend!r}, {warp_device!r}), num_envs={n}, seed=0, nthread={threads})\n"
        "td = env.reset()\n"
        f"for _ in range({steps}):\n"
        f"    td, td_next = env.step_and_maybe_reset(td.set('action', 0.1 * torch.randn({n}, 29)))\n"
        "    td = td_next\n"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(out.stdout.strip().splitlines()[-1]) / 2**20  # ru_maxrss is in KiB on Linux


def _paper_batch(n_frames: int, policy_dim: int, critic_dim: int, action_dim: int, gen: torch.Generator):
    """A synthetic collected batch [N, T] with the walking layout, for timing the update."""
    from tensordict import TensorDict

    t = 24
    n = n_frames // t
    td = TensorDict({
        "policy": torch.randn(n, t, policy_dim, generator=gen),
        "critic": torch.randn(n, t, critic_dim, generator=gen),
        "action": torch.randn(n, t, action_dim, generator=gen),
        "loc": 0.1 * torch.randn(n, t, action_dim, generator=gen),
        "scale": torch.ones(n, t, action_dim),
        "action_log_prob": -action_dim * 1.42 + 0.1 * torch.randn(n, t, generator=gen),
        "next": TensorDict({
            "critic": torch.randn(n, t, critic_dim, generator=gen),
            "reward": torch.randn(n, t, 1, generator=gen),
            "done": torch.rand(n, t, 1, generator=gen) < 0.01,
            "terminated": torch.rand(n, t, 1, generator=gen) < 0.005,
        }, batch_size=[n, t]),
    }, batch_size=[n, t])
    return td


def ppo_update_times(cfg_algo: dict[str, Any], n_frames: int, reps: int) -> tuple[float, float]:
    """Seconds of one PPO update (epochs x minibatches, paper networks) through blinddex's TorchRL-based
    learner, and of the same update written in plain torch, on identical batches (medians)."""
    from blinddex.algos.ppo import PPO, make_networks

    gen = torch.Generator().manual_seed(0)
    pd, cd, ad = 96, 102, 29
    batch = _paper_batch(n_frames, pd, cd, ad, gen)

    torch.manual_seed(0)
    nets = make_networks(pd, cd, ad, cfg_algo)
    ppo = PPO(nets, cfg_algo)

    def ours() -> float:
        b = batch.clone()
        t = time.perf_counter()
        ppo.update(b, generator=torch.Generator().manual_seed(1))
        return time.perf_counter() - t

    plain = _PlainTorchPPO(pd, cd, ad, cfg_algo)

    def theirs() -> float:
        b = batch.clone()
        t = time.perf_counter()
        plain.update(b)
        return time.perf_counter() - t

    ours(), theirs()  # warm-up
    t_ours, t_plain = [], []
    for _ in range(reps):  # interleaved, so machine noise hits both alike
        t_ours.append(ours())
        t_plain.append(theirs())
    return statistics.median(t_ours), statistics.median(t_plain)


class _PlainTorchPPO:
    """The same PPO update (RSL-RL semantics) in plain torch: the benchmark's reference for overhead."""

    def __init__(self, pd: int, cd: int, ad: int, cfg: dict[str, Any]):
        def mlp(i, o, hidden):
            layers, d = [], i
            for h in hidden:
                layers += [torch.nn.Linear(d, h), torch.nn.ELU()]
                d = h
            return torch.nn.Sequential(*layers, torch.nn.Linear(d, o))

        self.cfg = cfg
        self.actor, self.critic = mlp(pd, ad, cfg["actor_hidden"]), mlp(cd, 1, cfg["critic_hidden"])
        self.std = torch.nn.Parameter(torch.ones(ad))
        self.mean_p, self.std_p = torch.zeros(pd), torch.ones(pd)
        self.mean_c, self.std_c = torch.zeros(cd), torch.ones(cd)
        self.params = [*self.actor.parameters(), *self.critic.parameters(), self.std]
        self.opt = torch.optim.Adam(self.params, lr=float(cfg["lr"]))

    def _prepare(self, b) -> dict[str, torch.Tensor]:
        """Normalize inputs, run GAE over time (dim 1) and standardize advantages over the batch."""
        c = self.cfg
        gamma, lam, eps = float(c["gamma"]), float(c["lam"]), float(c["normalizer_eps"])
        pol = (b["policy"] - self.mean_p) / (self.std_p + eps)
        crit = (b["critic"] - self.mean_c) / (self.std_c + eps)
        ncrit = (b["next", "critic"] - self.mean_c) / (self.std_c + eps)
        with torch.no_grad():
            v = self.critic(crit)[..., 0]
            v_next = self.critic(ncrit)[..., 0]
            r = b["next", "reward"][..., 0]
            done = b["next", "done"][..., 0].float()
            term = b["next", "terminated"][..., 0].float()
            delta = r + gamma * v_next * (1 - term) - v
            adv = torch.zeros_like(r)
            last = torch.zeros_like(r[:, 0])
            for t in reversed(range(r.shape[1])):
                last = delta[:, t] + gamma * lam * (1 - done[:, t]) * last
                adv[:, t] = last
            ret = adv + v
            adv = (adv - adv.mean()) / adv.std().clamp_min(1e-4)
        n = adv.numel()
        return {
            "pol": pol.reshape(n, -1), "crit": crit.reshape(n, -1), "act": b["action"].reshape(n, -1),
            "mu": b["loc"].reshape(n, -1), "sig": b["scale"].reshape(n, -1), "logp": b["action_log_prob"].reshape(n),
            "adv": adv.reshape(n), "ret": ret.reshape(n), "v": v.reshape(n),
        }

    def _loss(self, f: dict[str, torch.Tensor], idx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """PPO loss (surrogate + clipped MSE value - entropy) and analytic KL on the minibatch idx."""
        c = self.cfg
        clip = float(c["clip"])
        mu = self.actor(f["pol"][idx])
        std = self.std.expand_as(mu)
        dist = torch.distributions.Normal(mu, std)
        logp = dist.log_prob(f["act"][idx]).sum(-1)
        with torch.no_grad():
            sig, mu_old = f["sig"][idx], f["mu"][idx]
            kl = torch.sum(torch.log(std / sig) + (sig**2 + (mu_old - mu) ** 2) / (2 * std**2) - 0.5, -1).mean()
        ratio = torch.exp(logp - f["logp"][idx])
        a = f["adv"][idx]
        surr = -torch.min(ratio * a, ratio.clamp(1 - clip, 1 + clip) * a).mean()
        value = self.critic(f["crit"][idx])[..., 0]
        v_old, ret = f["v"][idx], f["ret"][idx]
        v_clip = v_old + (value - v_old).clamp(-clip, clip)
        vloss = torch.max((value - ret) ** 2, (v_clip - ret) ** 2).mean()
        loss = surr + float(c["value_coef"]) * vloss - float(c["entropy_coef"]) * dist.entropy().sum(-1).mean()
        return loss, kl

    def first_loss(self, b) -> float:
        """The loss on the whole batch as one minibatch, before any step (for the equivalence test)."""
        f = self._prepare(b)
        return float(self._loss(f, torch.arange(f["adv"].numel()))[0].detach())

    def update(self, b) -> None:
        c = self.cfg
        f = self._prepare(b)
        n = f["adv"].numel()
        mbs = n // int(c["num_minibatches"])
        perm = torch.randperm(n)
        target = float(c["desired_kl"])
        for _ in range(int(c["num_epochs"])):
            for i in range(int(c["num_minibatches"])):
                loss, kl = self._loss(f, perm[i * mbs : (i + 1) * mbs])
                lr = self.opt.param_groups[0]["lr"]
                if kl > 2 * target:
                    lr = max(1e-5, lr / 1.5)
                elif 0 < kl < target / 2:
                    lr = min(1e-2, lr * 1.5)
                self.opt.param_groups[0]["lr"] = lr
                self.opt.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(self.params, float(c["max_grad_norm"]))
                self.opt.step()
        self.count = getattr(self, "count", 0)
        for key, dim in (("policy", "p"), ("critic", "c")):  # merge the batch into the running statistics
            x = b[key].reshape(-1, b[key].shape[-1])
            m, var = getattr(self, f"mean_{dim}"), getattr(self, f"std_{dim}") ** 2
            k, bm, bv = x.shape[0], x.mean(0), x.var(0, unbiased=False)
            tot = self.count + k
            delta = bm - m
            setattr(self, f"mean_{dim}", m + delta * k / tot)
            setattr(self, f"std_{dim}", ((var * self.count + bv * k + delta**2 * self.count * k / tot) / tot).sqrt())
        self.count += k


def mlp_macs(in_dim: int, hidden: list[int], out_dim: int) -> tuple[int, int]:
    """(multiply-adds of one forward pass per sample, those of its first layer) of an MLP."""
    sizes = [in_dim, *hidden, out_dim]
    return sum(a * b for a, b in zip(sizes, sizes[1:])), sizes[0] * sizes[1]


def update_flops(cfg: dict[str, Any], dims: tuple[int, int, int, int], frames: int) -> float:
    """Floating-point operations of the matrix products in one PPO + estimator update on `frames` samples:
    GAE's value passes (states and next states), epochs x (forward + backward) of actor, critic and estimator
    (the backward pass costs two forwards, less the first layer's unneeded input gradient), and the
    estimator's error pass before the update (two forwards)."""
    pd, cd, ad, td = dims
    algo, est = cfg["algo"], cfg["estimator"]
    epochs = int(algo["num_epochs"])
    total = 0.0
    for in_dim, hidden, out_dim in ((pd, algo["actor_hidden"], ad), (cd, algo["critic_hidden"], 1),
                                    (pd, est["hidden"], td)):
        macs, first = mlp_macs(in_dim, list(hidden), out_dim)
        total += 2.0 * epochs * frames * (3 * macs - first)
    total += 2.0 * 2 * frames * mlp_macs(cd, list(algo["critic_hidden"]), 1)[0]
    total += 2.0 * 2 * frames * mlp_macs(pd, list(est["hidden"]), td)[0]
    return total


def matmul_flops_per_s(precision: str, device: str = "cpu", reps: int = 20) -> float:
    """Measured rate of a representative product of the update (1536 x 1024 @ 1024 x 512, the quick scale's
    minibatch through the paper networks' widest layer) in the given precision, on torch's threads."""
    dtype = torch.bfloat16 if precision == "bf16" else torch.float32
    gen = torch.Generator().manual_seed(0)
    a = torch.randn(1536, 1024, generator=gen).to(device, dtype)
    b = torch.randn(1024, 512, generator=gen).to(device, dtype)
    for _ in range(3):
        a @ b
    times = []
    for _ in range(3):
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        t = time.perf_counter()
        for _ in range(reps):
            a @ b
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        times.append((time.perf_counter() - t) / reps)
    return 2.0 * 1536 * 1024 * 512 / min(times)


def training_iteration_times(n: int, precision: str, threads: int, iterations: int = 2,
                             device: str = "cpu", backend: str = "batch", warp_device: str = "cpu") -> dict[str, float]:
    """Seconds of full training iterations of the walking task (`imu_pe`, the train config's defaults: pushes,
    randomization, noise, paper networks and PPO settings) with `n` envs x 24 steps, split into collection,
    PPO update and estimator update (medians over `iterations` after one warm-up), plus the raw physics rate
    of the same env's Batch on the same threads (`raw_same_workload_runner`) for `train_vs_raw`, and the
    update's matrix-product lower bound (`update_flops` at the measured `matmul_flops_per_s`)."""
    from blinddex.algos.device import collector_devices, resolve_device
    from torchrl.collectors import Collector

    from blinddex.algos.estimator import EstimatorLearner
    from blinddex.algos.policy import acting_policy
    from blinddex.algos.ppo import PPO, make_networks
    from blinddex.algos.precision import apply_precision
    from blinddex.envs import make_env

    cfg = _walking_cfg(backend, warp_device)
    torch.manual_seed(0)
    env = make_env(cfg, num_envs=n, seed=0, nthread=threads)
    spec = env.observation_spec
    dims = (spec["policy"].shape[-1], spec["critic"].shape[-1], env.action_spec.shape[-1])
    dev = resolve_device(device)[0]
    nets = make_networks(*dims, cfg["algo"]).to(dev)
    ppo = PPO(nets, cfg["algo"])
    target_dim = spec["estimator_target"].shape[-1]
    est = EstimatorLearner(dims[0], target_dim, cfg["estimator"], cfg["algo"],
                           groups=env.estimator_error_groups, device=dev)
    apply_precision([nets.actor, nets.critic, est.estimator], precision)
    steps = int(cfg["algo"]["steps_per_env"])
    collector = Collector(env, acting_policy(env, nets.actor, est.estimator), frames_per_batch=n * steps,
                          total_frames=-1, auto_register_policy_transforms=False, **collector_devices(dev))
    gen = torch.Generator().manual_seed(1)
    parts: dict[str, list[float]] = {"collect_s": [], "ppo_update_s": [], "estimator_update_s": []}
    it = iter(collector)
    for i in range(iterations + 1):
        t0 = time.perf_counter()
        batch = next(it)
        t1 = time.perf_counter()
        ppo.update(batch, generator=gen)
        if dev.type == "cuda":
            torch.cuda.synchronize(dev)
        t2 = time.perf_counter()
        est.update(batch, lr=ppo.lr, generator=gen)
        if dev.type == "cuda":
            torch.cuda.synchronize(dev)
        t3 = time.perf_counter()
        if i:  # the first iteration warms up (allocations, oneDNN kernels)
            for key, v in zip(parts, (t1 - t0, t2 - t1, t3 - t2)):
                parts[key].append(v)
    collector.shutdown()
    out = {k: statistics.median(v) for k, v in parts.items()}
    out["iteration_s"] = sum(out.values())
    out["train_frames_per_s"] = n * steps / out["iteration_s"]
    out["raw_frames_per_s"] = interleaved_medians({"raw": raw_same_workload_runner(env, 25)}, 3)["raw"]
    env.close()
    out["matmul_gflops"] = matmul_flops_per_s(precision, str(dev)) / 1e9
    out["update_matmul_bound_s"] = update_flops(cfg, (*dims, target_dim), n * steps) / (out["matmul_gflops"] * 1e9)
    return out


def _version(dist: str) -> str:
    from importlib.metadata import version

    return version(dist)


def run(args: argparse.Namespace) -> dict[str, Any]:
    import mujoco
    import tensordict
    import torchrl

    from blinddex.robot import build_g1_spec

    cores = os.cpu_count() or 1
    threads = args.threads or cores
    cfg = _bench_cfg(args.window, args.backend, args.warp_device)
    n, reps, w = args.envs, args.reps, args.window
    log = (lambda *a: print(*a, file=sys.stderr, flush=True)) if not args.silent else (lambda *a: None)

    log(f"[bench] building: blinddex env N={n} ({args.backend} physics) with {threads} and 1 thread(s), raw "
        "batches, TorchRL MujocoEnv")
    env_all, env, close_all = env_runner(cfg, n, threads, w)
    env_one, env1, close_one = env_runner(cfg, n, 1, w)
    model, info = env.model, env.robot
    runners: dict[str, Runner] = {
        "env": env_all,
        "env_1thread": env_one,
        "raw": raw_same_workload_runner(env, w),
        "raw_1thread": raw_same_workload_runner(env1, w),
        "raw_const": raw_runner(model, info.keyframe, info.q_default, n, threads, w, env.decimation,
                                args.backend, cfg["env"]["warp"]),
    }
    with tempfile.TemporaryDirectory() as tmp:
        xml = Path(tmp) / "g1_scene.xml"
        spec = build_g1_spec(cfg["robot"])  # the env's model: same robot, floor, actuators and options
        spec.compile()
        xml.write_text(spec.to_xml())
        key_qpos = torch.as_tensor(model.key_qpos[info.keyframe], dtype=torch.float32)
        probe, closers = {}, {}
        for workers in sorted({1} if args.quick else {1, cores}):  # quick: no worker processes to start
            if n % workers == 0:
                once, closers[workers] = torchrl_runner(str(xml), key_qpos, env.q_default.clone(), n, w, workers)
                probe[workers] = interleaved_medians({"t": once}, 1)["t"]
                runners[f"torchrl_{workers}"] = once
        best_workers = max(probe, key=probe.get)
        for workers in probe:  # keep only the best worker count in the timed rounds
            if workers != best_workers:
                del runners[f"torchrl_{workers}"]
                closers.pop(workers)()
        log(f"[bench] TorchRL MujocoEnv probe (steps/s by workers): {probe}; timing {reps} interleaved rounds")
        rate = interleaved_medians(runners, reps)
        closers[best_workers]()
    close_all(), close_one()
    env.close(), env1.close()

    log(f"[bench] peak RSS of the env with N={args.rss_envs}")
    rss = _peak_rss_gib_subprocess(args.rss_envs, threads, 10, args.backend, args.warp_device)

    frames = args.update_frames
    log(f"[bench] PPO update on {frames} frames, paper networks")
    algo = dict(cfg["algo"])
    t_ours, t_plain = ppo_update_times(algo, frames, max(1, min(reps, 3)))

    from blinddex.algos.precision import resolve_precision

    from blinddex.algos.device import resolve_device

    device = str(resolve_device(args.device)[0])
    precision, why = resolve_precision(args.precision, device)
    iteration: dict[str, dict[str, float]] = {}
    for label, n_it in (("quick", args.quick_envs), ("paper", args.paper_envs)):
        if not n_it:
            continue
        for prec in sorted({precision, "fp32"}):
            log(f"[bench] training iterations, walking, {n_it} envs x 24 steps, {prec}")
            iteration[f"{label}_{prec}"] = training_iteration_times(n_it, prec, threads, args.iterations, device,
                                                                    args.backend, args.warp_device)
    quick, paper = iteration.get(f"quick_{precision}"), iteration.get(f"paper_{precision}")

    result = {
        "raw_steps_per_s": round(rate["raw"], 1),
        "env_steps_per_s": round(rate["env"], 1),
        "collector_vs_raw": round(rate["env"] / rate["raw"], 3),
        "vs_torchrl_mujocoenv": round(rate["env"] / rate[f"torchrl_{best_workers}"], 2),
        "thread_scaling": round(rate["env"] / rate["env_1thread"], 3),
        f"rss_gib_{args.rss_envs}": round(rss, 3),
        "ppo_update_vs_torch": round(t_ours / t_plain, 3),
        **({"train_vs_raw": round(quick["train_frames_per_s"] / quick["raw_frames_per_s"], 3),
            # the update's time over its matrix products' lower bound at the measured matmul rate, and the
            # train_vs_raw that collection at raw physics speed plus that bound alone would give
            "update_vs_matmul_bound": round((quick["ppo_update_s"] + quick["estimator_update_s"])
                                            / quick["update_matmul_bound_s"], 3),
            "train_vs_raw_ceiling": round(1.0 / (1.0 + quick["update_matmul_bound_s"] * quick["raw_frames_per_s"]
                                                 / (args.quick_envs * 24)), 3)} if quick else {}),
        **({f"iteration_s_{args.paper_envs}": round(paper["iteration_s"], 2)} if paper else {}),
        "backend": args.backend if args.backend == "batch" else f"warp ({args.warp_device})",
        "precision": precision,
        "precision_reason": why,
        "device": device,
        "iteration": {k: {m: float(f"{v:.4g}") for m, v in d.items()} for k, d in iteration.items()},
        "detail": {
            "raw_const_ctrl_steps_per_s": round(rate["raw_const"], 1),
            "raw_thread_scaling": round(rate["raw"] / rate["raw_1thread"], 3),
            "env_steps_per_s_1thread": round(rate["env_1thread"], 1),
            "raw_steps_per_s_1thread": round(rate["raw_1thread"], 1),
            "torchrl_mujocoenv_steps_per_s": round(rate[f"torchrl_{best_workers}"], 1),
            "torchrl_mujocoenv_workers": best_workers,
            "torchrl_mujocoenv_probe": {str(k): round(v, 1) for k, v in probe.items()},
            "ppo_update_s": round(t_ours, 6),  # 6 decimals: the quick update takes ~0.3 s, and 3 would
            # leave its quotient (ppo_update_vs_torch, 3 decimals) off by up to ~4e-3
            "ppo_update_plain_torch_s": round(t_plain, 6),
        },
        "targets": {"collector_vs_raw": ">= 0.85", "vs_torchrl_mujocoenv": ">= 3",
                    "thread_scaling": f">= {0.85 * cores:.2f} (0.85 x cores)", "rss_gib_4096": "<= 4",
                    "ppo_update_vs_torch": "<= 1.1", "train_vs_raw": ">= 0.5",
                    "iteration_s_4096": "<= 35"},
        "machine": {
            "cores": cores, "envs": n, "threads": threads, "window_steps": w, "reps": reps,
            "update_frames": frames, "platform": platform.platform(), "python": platform.python_version(),
            "mujoco": mujoco.__version__, "torch": torch.__version__, "torchrl": torchrl.__version__,
            "tensordict": tensordict.__version__, "torch_threads": torch.get_num_threads(),
            **({"mujoco_warp": _version("mujoco_warp"), "warp": _version("warp-lang")} if args.backend == "warp" else {}),
        },
        "mode": "quick" if args.quick else "default",
    }
    return result


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    args = cli.parse(
        argv, "python -m blinddex.bench", __doc__,
        cli.Key("envs", 512, "simulations N", type=cli.positive(int), metavar="N"),
        cli.Key("threads", 0, "MuJoCo threads (0: all cores)", type=cli.non_negative_int, metavar="N"),
        cli.Key("reps", 5, "interleaved timed rounds (medians)", type=cli.positive(int), metavar="N"),
        cli.Key("window", 25, "control steps per timed window (from standing)", type=cli.positive(int), metavar="N"),
        cli.Key("rss_envs", 4096, "N for the peak-memory measurement", type=cli.positive(int), metavar="N"),
        cli.Key("update_frames", 512 * 24, "frames in the timed PPO update", type=cli.positive(int), metavar="N"),
        cli.Key("precision", "auto", "network precision of the training-iteration figures (fp32 is always "
                                     "measured too)", choices=("auto", "fp32", "bf16")),
        cli.Key("device", "auto", "learner device of the training-iteration figures: cpu, cuda, cuda:N or auto (the "
                                  "physics always runs on the CPU threads)"),
        cli.Key("quick_envs", 256, "envs of the quick-scale iteration (0: skip)", type=cli.non_negative_int,
                metavar="N"),
        cli.Key("paper_envs", 4096, "envs of the paper-scale iteration (0: skip)", type=cli.non_negative_int,
                metavar="N"),
        cli.Key("iterations", 2, "timed training iterations per setting", type=cli.positive(int), metavar="N"),
        cli.Key("quick", False, "small settings, about a minute (for tests; the TorchRL baseline in one process "
                                "only)", switch=True),
        cli.Key("out", Path("bench.json"), "JSON file to write", type=Path, metavar="PATH"),
        cli.Key("silent", False, "no progress lines on stderr", switch=True),
        cli.Key("backend", "batch", "physics of every blinddex figure: batch (mujoco.batch) or warp (MuJoCo Warp)",
                choices=("batch", "warp")),
        cli.Key("warp_device", "cpu", "Warp device with backend=warp (cuda, cuda:1, cpu)"),
        epilog="Targets: collector_vs_raw >= 0.85, vs_torchrl_mujocoenv >= 3, thread_scaling >= 0.85 x cores, "
               "rss_gib_4096 <= 4, ppo_update_vs_torch <= 1.1.")
    from blinddex.algos.device import resolve_device

    resolve_device(args.device)  # a bad or absent device is one line now, not after minutes of benchmarking
    cli.check_output(args.out, "out", make_parents=False)  # before the work: the result is never lost
    if args.backend == "warp" and not re.fullmatch(r"cpu|cuda(:\d+)?", str(args.warp_device)):
        raise ConfigError(f"warp_device={args.warp_device} is not allowed: one of cpu, cuda, cuda:N (Warp's devices)")
    if args.quick:
        args.envs, args.reps, args.window = 32, 2, 10
        args.rss_envs, args.update_frames = 256, 16 * 24
        args.quick_envs, args.paper_envs, args.iterations = 16, 0, 1
    result = run(args)
    text = json.dumps(result, indent=2)
    print(text)
    try:
        args.out.write_text(text + "\n", encoding="utf-8")
    except OSError as exc:  # the result is on stdout above: say so
        raise ConfigError(f"out={args.out}: cannot be written ({exc.strerror or exc}); the result is printed "
                          f"above") from None
    print(f"[bench] written to {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
