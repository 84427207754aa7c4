"""The training runner: set up -> resume -> iterate -> checkpoint -> finish (evaluate), for any task and learner.

One iteration, in order: the Collector runs the learner's `collect_policy` (with the estimator for +SE) for
`steps_per_env` steps in every env -> `learner.update(batch)` -> `estimator.update(batch, lr=learner.lr)` ->
one metrics row (metrics.jsonl, wandb, the progress line) -> a checkpoint every `checkpoint_every` iterations.
The task and the learner say which of their metrics the progress line shows; the loop itself names neither.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Mapping

import torch
from torchrl.collectors import Collector

from blinddex.algos.registry import get_learner
from blinddex.algos.estimator import EstimatorLearner
from blinddex.algos.policy import acting_policy, sync_se_initial
from blinddex.algos.ppo import init_action_bias, init_action_mean, init_action_std, make_networks
from blinddex.algos.device import collector_devices, resolve_device, rng_state, set_rng_state
from blinddex.algos.precision import apply_precision, resolve_precision
from blinddex.algos.warmstart import apply_init_from, describe as describe_init_from
from blinddex.checkpoint import Checkpoint, layout_record
from blinddex.envs import make_env
from blinddex.envs.registry import check_task_variant, get_task
from blinddex.errors import BlindDexError, CheckpointError, ConfigError
from blinddex.evaluate import evaluate_run, format_metrics
from blinddex.runs import (MetricsLog, Progress, RunLock, RunLog, WandbLogger, WriteError, check_fork_iteration,
                           fork_files, fork_source, hold_interrupts, mujoco_log, prepare_run_dir, read_run_config,
                           remove_new_empty_dirs, remove_stale_temps, resumed_config, run_finished, truncate_metrics,
                           write_config, write_run_files, writing)

log = logging.getLogger("blinddex.train")

# Slurm sends SIGTERM on preemption and the `--signal` of the job before its time limit: submitit asks for
# SIGUSR2 by default, other set-ups use SIGUSR1. Each one checkpoints at the end of the current iteration; the
# handler that was installed before (submitit's requeue) then runs. The first Ctrl-C (SIGINT) does the same
# (and exits 130); a second one, while that stop is pending, stops at once (`Interrupted`).
PREEMPT_SIGNALS = (signal.SIGTERM, signal.SIGUSR1, signal.SIGUSR2, signal.SIGINT)

# progress-line fields every run shows (label -> metrics key); the task's and the learner's follow
PROGRESS_KEYS = {"reward": "mean_reward", "ep_len": "episode/length", "sim_fail": "sim_failures"}


class SimulationDiverged(BlindDexError):
    """More environments than `train.max_diverged_frac` failed in one iteration: the physics is unstable."""


class Preempted(Exception):
    """A preemption signal (or the first Ctrl-C) arrived: the run checkpointed at the end of its iteration and
    stops; `previous` is the handler to run then (submitit's requeue), None for Ctrl-C."""

    def __init__(self, signum: int, previous: Any):
        super().__init__(signum)
        self.signum, self.previous = signum, previous


class Interrupted(KeyboardInterrupt):
    """Ctrl-C stopped the run at once (a second Ctrl-C while the first one's checkpoint was pending, or one
    outside the training loop): its message says which checkpoint is kept. A KeyboardInterrupt, so that no
    library's `except Exception` swallows it; the entry point prints it as one line and exits 130."""


def episode_summary(ep: Mapping[str, Any]) -> dict[str, float | None]:
    """Means of the finished episodes' values (`episode/<key>`), their count, and `sim_failures`."""
    out: dict[str, float | None] = {"episodes": int(ep["return"].numel()) if "return" in ep else 0}
    for key, value in ep.items():
        if isinstance(value, torch.Tensor) and value.numel():
            mean = float(value.float().nanmean())  # NaN marks "did not happen" (e.g. no contact): skipped
            out[f"episode/{key}"] = mean if math.isfinite(mean) else None
    out["sim_failures"] = ep.get("sim_failures", 0)
    out["sim_failed_envs"] = ep.get("sim_failed_envs", 0)
    return out


class Runner:
    """One training run of a resolved config (a plain dict, as `config.yaml` holds it)."""

    def __init__(self, cfg: Mapping[str, Any]):
        self.cfg = cfg
        self.run_dir = Path(cfg["run_dir"])
        self.seed = int(cfg["seed"])
        self.iterations = int(cfg["train"]["iterations"])
        self.start_it, self.frames = 0, 0
        self.saved_it: int | None = None  # the iteration of the newest valid checkpoint.pt (None: none yet)
        self.env = self.learner = self.estimator = None
        self.forked: dict[str, Any] | None = None  # fork_from's source (runs.fork_source), for a new fork only
        self._stop: dict[str, int] = {}
        self._stale: list[str] = []  # temporary files a killed process left (removed by setup, logged by run)
        self.runlog = RunLog(self.run_dir / "train.log")  # opened by run(); until then `say` only prints
        self.nthread = int(cfg["env"]["nthread"])

    # ------------------------------------------------------------------ stages
    def run(self) -> Path | None:
        """Train (or resume) to `train.iterations`, then evaluate; None if the run had finished (skipped).

        The run directory is locked for the whole run (`runs.RunLock`): a second process on it is refused at
        once. A start refused before anything was written leaves no directory behind."""
        self._lock: RunLock | None = None
        started = False
        try:
            mode = self.setup()
            if mode == "skip":
                return None
            started = True
            with mujoco_log(self.run_dir / "mujoco.log"), RunLog(self.run_dir / "train.log") as self.runlog:
                if self._stale:  # in train.log too: what a killed writer left
                    log.warning("removed temporary files a killed process left in %s: %s", self.run_dir,
                                ", ".join(self._stale))
                self._log_start(mode)
                try:
                    try:
                        if mode in ("resume", "fork"):
                            self.resume()
                        else:
                            write_run_files(self.run_dir, self.cfg)
                        self.iterate()
                    finally:
                        if self.env is not None:
                            self.env.close()
                    self.finish()
                except WriteError as exc:  # a full disk: say what is kept and how to go on
                    raise WriteError(f"{exc}; {self._kept()}") from None
                except KeyboardInterrupt as exc:
                    stopped = Interrupted(str(exc) or f"Ctrl-C stopped the run at once; {self._kept('start again')}")
                    self.runlog.echo.warning("%s", stopped)  # train.log only: the entry point prints it
                    raise stopped from None
            return self.run_dir
        finally:
            if self._lock is not None:
                if not started:
                    self._lock.discard_if_unused()
                self._lock.release()
            if not started:
                remove_new_empty_dirs(self.run_dir)

    def setup(self) -> str:
        """Check everything that can fail before a file is written, then build env, learner and estimator.

        Returns the run directory's mode: "new", "resume" or "skip" (see `runs.prepare_run_dir`), or "fork" (a
        new run from `fork_from`'s checkpoint: `runs.fork_source`, `resume`)."""
        check_task_variant(self.cfg["task"]["name"], self.cfg["variant"]["name"])
        # fork_from: another run's checkpoint as this new run's start, checked before anything is written
        self.forked = fork_source(self.cfg, self.run_dir)
        # the learner's device (device auto -> cuda / cpu) and the network precision it runs (train.precision
        # auto -> fp32 / bf16), both recorded in config.yaml
        self.device, self.device_reason = resolve_device(str(self.cfg.get("device", "auto")))
        self.precision, self.precision_reason = resolve_precision(str(self.cfg["train"]["precision"]), str(self.device))
        self.cfg = cfg = {**self.cfg, "device_resolved": str(self.device),
                          "train": {**self.cfg["train"], "precision_resolved": self.precision}}
        learner_cls = get_learner(cfg["variant"]["learner"])
        if run_finished(self.run_dir, int(cfg["train"]["iterations"])) and not cfg["force"]:
            return prepare_run_dir(self.run_dir, False)  # says it is skipped
        prepared = learner_cls.prepare(cfg)
        if (self.run_dir / "config.yaml").exists() and not cfg["force"]:
            read_run_config(self.run_dir)  # a corrupt one is refused before the lock file is even touched
        self._lock = RunLock.acquire(self.run_dir)  # before anything is written; refused if another process has it
        mode = prepare_run_dir(self.run_dir, bool(cfg["force"]), dict(cfg))
        if mode == "skip":
            return mode
        if not (self.run_dir / ".lock").exists():  # force=true moved the old run (and its lock file) aside
            self._lock.release()
            self._lock = RunLock.acquire(self.run_dir)
        if mode == "new" and self.forked is not None:  # resume() loads the source's checkpoint, then writes
            mode = "fork"
        elif mode != "new":
            self.forked = None  # an existing run resumes from its own files (a fork happens once)
        # the lock is ours: no one else is writing here; run() logs what went (console and train.log)
        self._stale = remove_stale_temps(self.run_dir)
        # threads: what was asked for; 0 = all cores, which inside a Slurm job means the CPUs it was given
        slurm_cpus = int(os.environ.get("SLURM_CPUS_PER_TASK", "0") or 0)
        self.nthread = int(cfg["env"]["nthread"]) or slurm_cpus
        torch_threads = int(cfg["train"]["torch_threads"]) or slurm_cpus
        if torch_threads:
            torch.set_num_threads(torch_threads)
        torch.manual_seed(self.seed)
        self.env = env = make_env(cfg, num_envs=int(cfg["env"]["num_envs"]), seed=self.seed,
                                  nthread=self.nthread, teacher_variant=learner_cls.teacher_variant(prepared))
        spec = env.observation_spec
        self.dims = {"policy": spec["policy"].shape[-1], "critic": spec["critic"].shape[-1],
                     "action": env.action_spec.shape[-1], "estimator_target": spec["estimator_target"].shape[-1]}
        nets = make_networks(self.dims["policy"], self.dims["critic"], self.dims["action"], cfg["algo"])
        if env.variable_stiffness:  # resumed runs load their weights over this
            init_action_bias(nets, env.robot.nu, cfg["variant"]["stiffness_logit_init"])
        # init_from: warm-start actor and critic from another run (a new run only; a resumed one loads its checkpoint)
        self.cfg = cfg = apply_init_from(cfg, nets, env, mode, self.run_dir)
        # a per-joint initial std (a mapping) is asked for explicitly: it wins over a warm start's copied std
        init_action_std(nets, cfg["algo"]["init_noise_std"], env.robot.joint_names)
        init_action_mean(nets, cfg["algo"].get("init_action_mean"), env.robot.joint_names)  # the same
        nets = nets.to(self.device)
        self.update_gen = torch.Generator().manual_seed(self.seed + 1)
        self.learner = learner_cls.build(cfg, env, nets, prepared, self.iterations, self.seed)
        self.estimator = EstimatorLearner(self.dims["policy"], self.dims["estimator_target"], cfg["estimator"],
                                          cfg["algo"], groups=env.estimator_error_groups, device=self.device)
        apply_precision([nets.actor, nets.critic, self.estimator.estimator], self.precision)
        return mode

    def resume(self) -> None:
        """Restore networks, optimizers, normalizers and random states; cut metrics.jsonl back to the checkpoint;
        stagger the envs' first time-outs (their cut episodes stay out of the statistics). A fork does the same
        from a copy of its source's checkpoint, and writes its files only once that copy has loaded."""
        path = self.run_dir / "checkpoint.pt"
        if self.forked is not None:  # the copy loaded is the one kept: a source still training moves on meanwhile
            path = self.run_dir / f".checkpoint.pt.tmp{os.getpid()}"
            with writing(path):
                shutil.copyfile(Path(self.forked["run"]) / "checkpoint.pt", path)
        try:
            if path.exists():
                self._load(path)
            if self.forked is not None:
                self._fork(path)
                return
        finally:
            if self.forked is not None and path.exists():
                path.unlink()  # a fork that failed to load: nothing of it stays
        kept = truncate_metrics(self.run_dir / "metrics.jsonl", self.start_it)
        if self.start_it > self.iterations:  # the run is longer than asked: it stays as it is
            self.runlog.say(f"the checkpoint of {self.run_dir} is at iteration {self.start_it}, past train.iterations="
                            f"{self.iterations}: nothing to train; the run keeps its {self.start_it} iterations")
            self.iterations = self.start_it
            self.cfg = {**self.cfg, "train": {**self.cfg["train"], "iterations": self.start_it}}
        else:
            self.runlog.say(f"resuming {self.run_dir} from iteration {self.start_it} (metrics.jsonl keeps {kept} rows)")
        write_config(self.run_dir, resumed_config(read_run_config(self.run_dir), self.cfg, self.start_it))

    def _load(self, path: Path) -> None:
        ckpt = Checkpoint.load(path)
        self._check_teacher(ckpt)
        try:
            self.learner.load_state_dict(ckpt.learner_state)
            self.estimator.load_state_dict(ckpt.estimator_state)
        except (KeyError, RuntimeError, ValueError) as exc:
            shown = Path(self.forked["run"]) / "checkpoint.pt" if self.forked is not None else path
            detail = " ".join(str(exc).split())  # torch's is several lines: one, its first mismatch first
            detail = detail if len(detail) <= 300 else detail[:300] + " ..."
            raise CheckpointError(f"checkpoint {shown} does not fit this run: {detail}") from None
        torch.set_rng_state(ckpt.rng["torch"])
        set_rng_state(ckpt.rng, self.device)
        self.env.generator.set_state(ckpt.rng["env"])
        self.update_gen.set_state(ckpt.rng["update"])
        self.start_it, self.frames = ckpt.iteration, ckpt.frames
        self.saved_it = ckpt.iteration
        # the envs restart together: spread their first time-outs, or a policy that survives would time out
        # in bursts, every episode length, for hundreds of iterations (`stagger_episode_ends`); the
        # collector's first reset applies it
        self.env.stagger_episode_ends()

    def _check_teacher(self, ckpt: Checkpoint) -> None:
        """A resumed run learns from the teacher it started with: one whose recorded checkpoint still exists and is
        another file than this config's teacher is refused (a fork may change it: its config says so)."""
        old, new = ckpt.teacher, self.learner.teacher_path
        if self.forked is not None or not old or not new or not Path(old).exists():
            return
        if not Path(old).samefile(new):
            raise ConfigError(f"{self.run_dir} learned from the teacher {old}, not {new}: resume it with "
                              f"teacher={Path(old).parent} (or fork_from it to change the teacher)")

    def _fork(self, copy: Path) -> None:
        """The loaded fork's files and learning rate (`fork_files`, `Learner.fork_lr`)."""
        check_fork_iteration(self.cfg["fork_from"], self.start_it, self.iterations)
        said = self.learner.fork_lr(self.forked["config"], self.cfg, self.start_it + 1)
        kept = fork_files(self.forked, self.run_dir, self.cfg, self.start_it, copy)
        self.runlog.say(f"forked {self.forked['run']} at its iteration {self.start_it} into {self.run_dir} "
                        f"(metrics.jsonl keeps its {kept} rows; the source is not touched)")
        if said:
            self.runlog.say(f"fork: {said}")

    def iterate(self) -> None:
        """Collect and update until `train.iterations`; a preemption signal checkpoints and raises Preempted."""
        cfg, env = self.cfg, self.env
        n, steps = int(cfg["env"]["num_envs"]), int(cfg["algo"]["steps_per_env"])
        remaining = self.iterations - self.start_it
        if remaining <= 0:
            return
        metrics = MetricsLog(self.run_dir / "metrics.jsonl")
        wandb_log = WandbLogger(dict(cfg), self.run_dir)
        progress = Progress(self.iterations, first=self.start_it + 1, echo=self.runlog)
        fields = {**PROGRESS_KEYS, **get_task(cfg["task"]["name"]).progress_keys, **self.learner.progress_keys,
                  "est_err": "estimator/err"}
        self.learner.begin_iteration(self.start_it + 1)
        env.set_training_iteration(self.start_it + 1)  # the events' curricula (pushes ramped in, if configured)
        policy = acting_policy(env, self.learner.collect_policy, self.estimator.estimator)
        collector = Collector(env, policy, frames_per_batch=n * steps, total_frames=n * steps * remaining,
                              auto_register_policy_transforms=False, **collector_devices(self.device))
        if env.cut_episodes:  # a resumed run (the collector has reset the envs)
            self.runlog.say(f"{env.cut_episodes} of {n} envs start with a staggered time-out (first episodes left "
                            "out of the statistics)")
        previous = self._install_signal_handlers()
        t_last = time.monotonic()
        try:
            for it, batch in enumerate(collector, start=self.start_it + 1):
                t_collected = time.monotonic()
                stats = self.learner.update(batch, generator=self.update_gen)
                stats.update(self.estimator.update(batch, lr=self.learner.lr, generator=self.update_gen))
                sync_se_initial(env, self.estimator.estimator)  # +SE episode start: the targets' mean
                t_updated = time.monotonic()
                self.frames += batch.numel()
                row = {"iteration": it, "frames": self.frames, "fps": batch.numel() / (t_updated - t_last),
                       "collect_s": t_collected - t_last, "update_s": t_updated - t_collected,
                       "mean_reward": float(batch["next", "reward"].mean()),
                       **episode_summary(env.pop_episode_stats()), **env.curriculum(), **stats}
                t_last = t_updated
                metrics.write(row)
                wandb_log.log(row, step=it)
                progress.line(it, row["fps"], {label: row.get(key) for label, key in fields.items()})
                self._check_divergence(it, row["sim_failed_envs"], n)
                self.learner.begin_iteration(it + 1)
                env.set_training_iteration(it + 1)
                video = int(cfg["train"]["video_every"]) > 0 and it % int(cfg["train"]["video_every"]) == 0
                stop = bool(self._stop)  # read once: a signal from here on stops at the next iteration's end
                if it % int(cfg["train"]["checkpoint_every"]) == 0 or it == self.iterations or stop or video:
                    self.save_checkpoint(it)
                if video and not stop:
                    self._rollout_video(it, wandb_log)
                    t_last = time.monotonic()  # the next row's collect time and fps exclude the render
                if stop:
                    signum = self._stop["signum"]
                    # Ctrl-C: never Python's own handler (it would raise KeyboardInterrupt after the checkpoint)
                    then_handler = previous.get(signum) if signum != signal.SIGINT else None
                    then = ("the scheduler's handler requeues the job, which resumes from this checkpoint"
                            if callable(then_handler) else "start the same command again to resume")
                    name = " (Ctrl-C)" if signum == signal.SIGINT else ""
                    log.warning("signal %d%s: checkpointed iteration %d; stopping (%s)", signum, name, it, then)
                    raise Preempted(signum, then_handler)
        finally:
            try:
                collector.shutdown()
                metrics.close()
                wandb_log.finish()
            finally:  # after the clean-up: a Ctrl-C during it is still this run's, not a traceback
                for sig, handler in previous.items():
                    signal.signal(sig, handler)
        log.info("training finished: %d iterations, %d frames; checkpoint %s", self.iterations, self.frames,
                 self.run_dir / "checkpoint.pt")

    def _rollout_video(self, it: int, wandb_log) -> None:
        """A short video of the checkpoint just written (`python -m blinddex.render` in a subprocess, which picks
        its own OpenGL backend: one env, deterministic actions, the true and the estimated object):
        <run>/videos/it<N>.mp4 with its frame strip, and wandb's `rollout`. A failure (no OpenGL on this machine)
        is one warning, and videos stop for this run."""
        if getattr(self, "_videos_off", False):
            return
        out = self.run_dir / "videos" / f"it{it:05d}.png"
        with writing(out.parent):
            out.parent.mkdir(exist_ok=True)
        cmd = [sys.executable, "-m", "blinddex.render", "--run", str(self.run_dir), "--seconds",
               str(float(self.cfg["train"]["video_seconds"])), "--frames", "4", "--size", "320", "--seed", str(it),
               "--out", str(out)]
        t0 = time.monotonic()
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
            ok = proc.returncode == 0 and out.with_suffix(".mp4").is_file()
            why = (proc.stderr.strip().splitlines() or ["no output"])[-1] if not ok else ""
        except (OSError, subprocess.SubprocessError) as exc:
            ok, why = False, f"{type(exc).__name__}: {exc}"
        if not ok:
            self._videos_off = True
            self.runlog.say(f"warning: no rollout videos for this run (render failed: {why[:300]})")
            return
        wandb_log.video(out.with_suffix(".mp4"), step=it, fps=50)
        log.info("rollout video %s (%.0f s)", out.with_suffix(".mp4"), time.monotonic() - t0)

    def _check_divergence(self, it: int, failed_envs: int, n: int) -> None:
        """Stop with one clear error when too many environments' simulations failed in this iteration."""
        if not failed_envs:
            return
        limit = float(self.cfg["train"]["max_diverged_frac"])
        log.warning("iteration %d: the simulation failed (diverged) in %d of %d environments; they were reset "
                    "(MuJoCo's messages: %s)", it, failed_envs, n, self.run_dir / "mujoco.log")
        if failed_envs > limit * n:
            raise SimulationDiverged(
                f"the simulation diverged in {failed_envs} of {n} environments in iteration {it} (more than "
                f"train.max_diverged_frac={limit:g}): the physics is unstable (robot.option.timestep, gains, "
                f"actions); MuJoCo's messages are in {self.run_dir / 'mujoco.log'}")

    def save_checkpoint(self, iteration: int) -> None:
        """checkpoint.pt of this iteration, written atomically (a failure keeps the previous one). A Ctrl-C
        during the write takes effect once it is complete, so that what a stop reports kept is what is on disk."""
        cfg = self.cfg
        ckpt = Checkpoint(
            iteration=iteration, frames=self.frames, task=cfg["task"]["name"], variant=cfg["variant"]["name"],
            robot=cfg["robot"]["name"], learner=self.learner.name, dims=self.dims,
            policy_layout=layout_record(self.env.policy_layout), learner_state=self.learner.state_dict(),
            estimator_state=self.estimator.state_dict(), teacher=self.learner.teacher_path,
            extra={"critic_layout": layout_record(self.env.critic_layout)},  # what init_from maps a critic through
            rng={"torch": torch.get_rng_state(), "env": self.env.generator.get_state(),
                 "update": self.update_gen.get_state(), **rng_state(self.device)},
        )
        with hold_interrupts():
            ckpt.save(self.run_dir / "checkpoint.pt")
            self.saved_it = iteration

    def _kept(self, then: str = "free space and start the same command again") -> str:
        """What a stopped run keeps, and how to go on: '<run>/checkpoint.pt (iteration 5) is kept; ... to resume'."""
        if self.saved_it is None:
            return f"no checkpoint had been written yet; {then} to start the run"
        return f"{self.run_dir / 'checkpoint.pt'} (iteration {self.saved_it}) is kept; {then} to resume"

    def finish(self) -> None:
        """The final evaluation into eval.json (unless eval.enabled is false)."""
        ev = self.cfg["eval"]
        if ev["enabled"]:
            result = evaluate_run(self.run_dir, int(ev["episodes"]), int(ev["seed"]), int(ev["max_envs"]),
                                  self.nthread, say=self.runlog.say, final=True)
            self.runlog.say(f"evaluation ({result['episodes']} episodes): " + format_metrics(result["metrics"]))
        self.runlog.say(f"results in {self.run_dir}: metrics.jsonl, checkpoint.pt"
                        + (", eval.json" if ev["enabled"] else ""))

    # ------------------------------------------------------------------ helpers
    def _install_signal_handlers(self) -> dict[int, Any]:
        """SIGTERM / SIGUSR1 / SIGUSR2 (preemption, time-out) and the first Ctrl-C: stop after this iteration.
        A Ctrl-C while that stop is pending stops at once (`Interrupted`, raised where the program is: the
        checkpoint on disk is the last complete one, as writes are atomic); later ones are ignored while the run
        cleans up. Returns the handlers they replace (empty off the main thread, where Python allows none)."""
        if threading.current_thread() is not threading.main_thread():
            return {}

        def on_signal(signum, frame):
            if signum == signal.SIGINT and self._stop:
                if self._stop.get("interrupted"):
                    return
                self._stop["interrupted"] = 1
                raise Interrupted(f"a second Ctrl-C stopped the run at once; {self._kept('start again')}")
            self._stop.setdefault("signum", signum)

        # a SIGINT ignored when the process started (a shell's background job, nohup) stays ignored
        signals = [sig for sig in PREEMPT_SIGNALS if not (sig == signal.SIGINT
                                                          and signal.getsignal(sig) is signal.SIG_IGN)]
        return {sig: signal.signal(sig, on_signal) for sig in signals}

    def _log_start(self, mode: str) -> None:
        """The run's first lines in train.log: what it is, where it runs (a resumed or requeued run appends)."""
        c = self.cfg
        job = os.environ.get("SLURM_JOB_ID")
        started = {"fork": "forked", "resume": "resuming"}.get(mode, "new")
        log.info("%s run %s: task=%s variant=%s seed=%d envs=%d iterations=%d, policy %d / critic %d dims%s",
                 started, self.run_dir, c["task"]["name"], c["variant"]["name"],
                 self.seed, int(c["env"]["num_envs"]), self.iterations, self.dims["policy"], self.dims["critic"],
                 f"; Slurm job {job} (restart {os.environ.get('SLURM_RESTART_COUNT', '0')}) on "
                 f"{socket.gethostname()}" if job else "")
        if self.env.backend == "warp":
            physics = f"MuJoCo Warp on {self.env.sim.device} (float32)"
        else:
            physics = f"{self.nthread or 'all'} MuJoCo CPU threads"
        log.info("learner device %s (%s); physics on %s, torch on %d", self.device, self.device_reason, physics,
                 torch.get_num_threads())
        log.info("network precision %s (%s)", self.precision, self.precision_reason)
        if c.get("init_from"):
            # a "resume" without a checkpoint (killed before its first one) starts over and is warm-started
            resumed = mode == "resume" and (self.run_dir / "checkpoint.pt").exists()
            log.info("%s", describe_init_from(c, resumed=resumed))
