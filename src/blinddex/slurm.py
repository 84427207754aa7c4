"""Slurm for blinddex: jobs sized by what a run uses, checked against the partition, chained by dependencies.

`hydra/launcher=slurm` (conf/hydra/launcher/slurm.yaml) is Hydra's submitit launcher with four changes:

1. **Sizing** — the request follows the run: `gpus_per_node` is 1 only for `device=cuda[:N]`, `cpus_per_task`
   is `env.nthread` (0 = all cores: 16 are asked for), `mem_gb` comes from the measured footprint at the run's
   `env.num_envs` and evaluation envs (`memory_gb`). Each stays an override (`hydra.launcher.mem_gb=...`).
2. **Checked before submitting** — the request is compared with the partition's nodes (`sinfo`); a job that
   cannot fit is refused in one line naming the knob and the limit, and nothing is submitted.
3. **Dependencies instead of a waiting client** — every submitted job is recorded in
   `<runs_root>/.submitit/jobs.jsonl`; a distilled (DAgger) job whose teacher is still queued or running is
   submitted with `--dependency=afterok:<the teacher's job>` (and `--kill-on-invalid-dep=yes`: a failed teacher
   cancels its student). With `hydra.launcher.wait=false` the launcher prints the job ids and returns at once;
   `blinddex.sweep` submits every stage that way and exits.
4. **No silent waiting** — with `wait=true` (the default of `train -m`) the launcher reports every job's
   state and Slurm's reason as they change; a job Slurm can never start (PartitionConfig, ...) is cancelled and
   reported in one line.
"""

from __future__ import annotations

import json
import logging
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

from blinddex.errors import ConfigError

log = logging.getLogger("blinddex.slurm")

# Peak resident memory of one training process, measured on this code with
#   /usr/bin/time -v python -m blinddex.train task=T variant=V env.num_envs=N train.iterations=1 eval.enabled=false
# walking imu_pe: 0.56 GiB at N=256, 1.68 GiB at 2048; football privileged (the largest): 2.91 GiB at 2048.
# GiB = BASE + PER_ENV x envs (the football slope), for the larger of the training and evaluation env counts;
# jobs ask for MARGIN x that, rounded up to whole GB, at least MIN_GB.
MEMORY_BASE_GIB = 0.4
MEMORY_PER_ENV_GIB = 1.25e-3
MEMORY_MARGIN = 1.5
MEMORY_MIN_GB = 2
DEFAULT_CPUS = 16  # env.nthread=0 ("all cores"): what a job asks for

# Slurm's pending reasons that never clear by waiting
HOPELESS_REASONS = ("PartitionConfig", "PartitionNodeLimit", "PartitionTimeLimit", "BadConstraints",
                    "DependencyNeverSatisfied", "InvalidAccount", "InvalidQOS")


def gpus_for(device: Any) -> int:
    """GPUs a job asks for: one for `cuda` (N + 1 for `cuda:N`, so that the job sees a GPU N), none otherwise
    (`auto` in a job given no GPU resolves to cpu)."""
    d = str(device)
    if d.startswith("cuda:") and d[5:].isdigit():
        return int(d[5:]) + 1
    return 1 if d == "cuda" else 0


def cpus_for(nthread: Any) -> int:
    """CPUs a job asks for: its MuJoCo threads (`env.nthread`; 0 = all cores -> DEFAULT_CPUS)."""
    n = int(nthread)
    return n if n > 0 else DEFAULT_CPUS


def memory_gb(num_envs: Any, eval_episodes: Any = 0, eval_max_envs: Any = 0) -> int:
    """Memory a job asks for (GB): the measured footprint at the larger of its training envs and its evaluation
    envs (min(episodes, max_envs)), with MEMORY_MARGIN."""
    envs = max(int(num_envs), min(int(eval_episodes), int(eval_max_envs)))
    gib = MEMORY_BASE_GIB + MEMORY_PER_ENV_GIB * envs
    return max(MEMORY_MIN_GB, math.ceil(MEMORY_MARGIN * gib))


def register_resolvers() -> None:
    """${blinddex_gpus:${device}}, ${blinddex_cpus:${env.nthread}},
    ${blinddex_mem_gb:${env.num_envs},${eval.episodes},${eval.max_envs}}."""
    from omegaconf import OmegaConf

    for name, fn in (("blinddex_gpus", gpus_for), ("blinddex_cpus", cpus_for), ("blinddex_mem_gb", memory_gb)):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, fn)


register_resolvers()  # also in a job process, which imports this module to unpickle its launcher


# ---------------------------------------------------------------------- what the partition offers
def _run(cmd: Sequence[str]) -> str:
    try:
        out = subprocess.run(list(cmd), capture_output=True, text=True, timeout=60)
    except FileNotFoundError:
        raise ConfigError(f"hydra/launcher=slurm: `{cmd[0]}` is not on PATH (is this a Slurm login node?)") from None
    except subprocess.TimeoutExpired:
        raise ConfigError(f"hydra/launcher=slurm: `{' '.join(cmd)}` did not answer in 60 s (slurmctld down?)") from None
    if out.returncode != 0:
        raise ConfigError(f"hydra/launcher=slurm: `{' '.join(cmd)}` failed: {' '.join(out.stderr.split())[:300]}")
    return out.stdout


def parse_minutes(text: str) -> float:
    """A Slurm time limit ("infinite", "30", "2:00:00", "1-00:00:00") in minutes."""
    text = text.strip()
    if text in ("infinite", "UNLIMITED", ""):
        return math.inf
    days, _, rest = text.rpartition("-")
    try:
        parts = [int(p) for p in rest.split(":")]
        int(days or 0)
    except ValueError:  # "n/a" and the like: no limit we can compare with
        return math.inf
    if len(parts) == 1:
        h, m, s = 0, parts[0], 0
    elif len(parts) == 2:
        h, m, s = 0, parts[0], parts[1]
    else:
        h, m, s = parts[-3:]
    return (int(days) if days else 0) * 1440 + h * 60 + m + s / 60


def partition_nodes(partition: str | None) -> tuple[str, list[dict[str, Any]]]:
    """(partition name, its node kinds: cpus, memory_mb, gpus, time limit in minutes) from `sinfo`."""
    lines = _run(["sinfo", "-h", "-o", "%P|%c|%m|%G|%l"]).split("\n")
    rows = [line.split("|") for line in lines if line.strip()]
    names = [r[0].rstrip("*") for r in rows]
    if partition is None:
        default = [r[0].rstrip("*") for r in rows if r[0].endswith("*")]
        if not default:
            raise ConfigError("hydra/launcher=slurm: this cluster has no default partition; set "
                              f"hydra.launcher.partition (one of {', '.join(sorted(set(names)))})")
        partition = default[0]
    kinds = []
    for r in rows:
        if r[0].rstrip("*") != partition:
            continue
        gpus = 0
        for g in r[3].split(","):  # gres like gpu:2, gpu:a100:4(S:0-1)
            fields = g.split("(")[0].split(":")
            if fields[0] == "gpu" and fields[-1].isdigit():
                gpus += int(fields[-1])
        kinds.append({"cpus": int(r[1].rstrip("+")), "memory_mb": int(r[2].rstrip("+")), "gpus": gpus,
                      "minutes": parse_minutes(r[4])})
    if not kinds:
        raise ConfigError(f"hydra.launcher.partition={partition}: no such partition (partitions: "
                          f"{', '.join(sorted(set(names)))})")
    return partition, kinds


def check_request(params: Mapping[str, Any], kinds: list[dict[str, Any]], partition: str) -> None:
    """One clear error when no node of the partition can hold the job (nothing is submitted)."""
    cpus = int(params.get("cpus_per_task") or 1) * int(params.get("tasks_per_node") or 1)
    mem_mb = 1024 * int(params.get("mem_gb") or 0)
    gpus = int(params.get("gpus_per_node") or 0)
    minutes = float(params.get("timeout_min") or 0)
    best = {k: max(n[k] for n in kinds) for k in ("cpus", "memory_mb", "gpus", "minutes")}
    if gpus > best["gpus"]:
        raise ConfigError(f"partition {partition} has no node with {gpus} GPU(s) (most: {best['gpus']}): run the "
                          f"learner on the CPU with device=cpu (hydra.launcher.gpus_per_node follows it), or "
                          f"choose a GPU partition with hydra.launcher.partition")
    if cpus > best["cpus"]:
        raise ConfigError(f"the job asks for {cpus} CPUs, the largest node of partition {partition} has "
                          f"{best['cpus']}: set env.nthread={best['cpus']} (hydra.launcher.cpus_per_task follows it)")
    if mem_mb > best["memory_mb"]:
        raise ConfigError(f"the job asks for hydra.launcher.mem_gb={mem_mb // 1024} GB, the largest node of partition "
                          f"{partition} has {best['memory_mb'] / 1024:.1f} GB: lower hydra.launcher.mem_gb (or "
                          f"env.num_envs, which it follows)")
    if minutes > best["minutes"]:
        raise ConfigError(f"hydra.launcher.timeout_min={minutes:g} exceeds partition {partition}'s time limit "
                          f"({best['minutes']:g} min): lower hydra.launcher.timeout_min (jobs requeue and resume)")
    fits = [n for n in kinds if n["cpus"] >= cpus and n["memory_mb"] >= mem_mb and n["gpus"] >= gpus]
    if not fits:
        raise ConfigError(f"no single node of partition {partition} has {cpus} CPUs, {mem_mb // 1024} GB and {gpus} "
                          f"GPU(s) together: lower env.nthread, hydra.launcher.mem_gb or device")


# ---------------------------------------------------------------------- job records and states
def registry_path(sweep_dir: str | Path) -> Path:
    return Path(sweep_dir) / ".submitit" / "jobs.jsonl"


def record_jobs(sweep_dir: str | Path, entries: list[dict[str, Any]]) -> None:
    path = registry_path(sweep_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as f:
        for e in entries:
            f.write(json.dumps(e) + "\n")


def recorded_jobs(sweep_dir: str | Path) -> dict[str, dict[str, Any]]:
    """The latest recorded submission of each run directory (absolute path -> entry)."""
    path = registry_path(sweep_dir)
    out: dict[str, dict[str, Any]] = {}
    if path.is_file():
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                e = json.loads(line)
                out[e["run_dir"]] = e
            except (ValueError, KeyError, TypeError):
                continue
    return out


def queue_states(job_ids: Sequence[str]) -> dict[str, tuple[str, str]]:
    """job id -> (state, reason) of the jobs still in the queue (`squeue`); finished jobs are absent."""
    if not job_ids or shutil.which("squeue") is None:
        return {}
    # -r: one line per array task (a pending array is otherwise one line, "J_[0-4%20]")
    out = subprocess.run(["squeue", "-r", "-h", "-j", ",".join(job_ids), "-o", "%i|%T|%r"], capture_output=True,
                         text=True, timeout=60)
    states = {}
    for line in out.stdout.splitlines():
        parts = line.strip().split("|")
        if len(parts) == 3:
            states[parts[0]] = (parts[1], parts[2])
    return states


def accounted_state(job_id: str) -> str:
    """The job's state in Slurm's accounting (`sacct`), e.g. COMPLETED / FAILED; "" when it has none yet."""
    if shutil.which("sacct") is None:
        return ""
    out = subprocess.run(["sacct", "-n", "-X", "-P", "-j", job_id, "-o", "State"], capture_output=True, text=True,
                         timeout=60)
    lines = [line.strip() for line in out.stdout.splitlines() if line.strip()]
    return lines[-1] if lines else ""


def is_hopeless(state: str, reason: str) -> bool:
    return state == "PENDING" and any(reason.startswith(r) for r in HOPELESS_REASONS)


def _blocking_knob(reason: str) -> str:
    if reason.startswith("Dependency"):
        return "its teacher's job failed; see the teacher's train.log"
    if reason.startswith("PartitionTimeLimit"):
        return "lower hydra.launcher.timeout_min"
    return "lower env.nthread, hydra.launcher.mem_gb or the GPUs (device=cpu), or choose hydra.launcher.partition"


# ---------------------------------------------------------------------- the launcher
try:
    from hydra_plugins.hydra_submitit_launcher.submitit_launcher import SlurmLauncher as _SubmititSlurm
except ImportError:  # the slurm extra is not installed: the config says how to install it
    _SubmititSlurm = object  # type: ignore[assignment,misc]


class SlurmLauncher(_SubmititSlurm):  # type: ignore[misc,valid-type]
    """Hydra's submitit Slurm launcher, sized, checked and chained (see the module docstring)."""

    def __init__(self, wait: bool = True, poll_s: float = 30.0, check_partition: bool = True, **params: Any):
        if _SubmititSlurm is object:
            raise ConfigError('hydra/launcher=slurm needs the submitit launcher: pip install -e ".[slurm]"')
        self.wait, self.poll_s, self.check_partition = bool(wait), float(poll_s), bool(check_partition)
        super().__init__(**params)

    def _job_run_dir(self, overrides: Sequence[str]) -> tuple[str, str | None, tuple[int, int, int]]:
        """(the job's run directory, its teacher's run directory (DAgger, kickstarting) or None, absolute; the (GPUs, CPUs, GB)
        its own config asks for)."""
        from omegaconf import OmegaConf

        from blinddex.algos.teacher import teacher_location

        cfg = self.hydra_context.config_loader.load_sweep_config(self.config, list(overrides))
        sweep = cfg.hydra.sweep
        run_dir = Path(str(sweep.dir)) / str(sweep.subdir)
        plain = OmegaConf.to_container(cfg, resolve=False)
        plain.pop("hydra", None)
        plain = OmegaConf.to_container(OmegaConf.create(plain), resolve=True)
        teacher = None
        if plain["variant"].get("learner") == "dagger" or plain["algo"].get("kickstart") is not None:
            plain["runs_root"] = str(sweep.dir)
            teacher = str(teacher_location(plain).parent.resolve())
        size = (gpus_for(plain["device"]), cpus_for(plain["env"]["nthread"]),
                memory_gb(plain["env"]["num_envs"], plain["eval"]["episodes"], plain["eval"]["max_envs"]))
        return str(run_dir.resolve()), teacher, size

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int):
        try:
            return self._launch(job_overrides, initial_job_idx)
        except ConfigError as exc:  # one line, exit 2, nothing (more) submitted
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)

    def _launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int):
        import submitit
        from hydra.core.singleton import Singleton
        from hydra.core.utils import JobReturn, JobStatus, filter_overrides
        from omegaconf import OmegaConf

        params = dict(self.params)
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        if self.check_partition:
            partition, kinds = partition_nodes(params.get("partition"))
            check_request(params, kinds, partition)
        else:
            partition = params.get("partition") or "(default)"
        log.info("Slurm partition %s: %s CPUs, %s GB, %s GPU(s) per job, %s min per job (requeued after)",
                 partition, params.get("cpus_per_task"), params.get("mem_gb"), params.get("gpus_per_node") or 0,
                 params.get("timeout_min"))

        # which job waits for which: a student for its teacher's queued / running job
        recorded = recorded_jobs(sweep_dir)
        queued = queue_states([e["job_id"] for e in recorded.values()])  # recorded jobs still queued / running
        from blinddex.runs import run_finished

        groups: dict[str, list[int]] = {}
        dirs, waits_for, sizes, already = [], [], set(), {}
        for i, overrides in enumerate(job_overrides):
            run_dir, teacher, size = self._job_run_dir(overrides)
            sizes.add(size)
            dirs.append(run_dir)
            entry = recorded.get(run_dir)
            if entry is not None and entry["job_id"] in queued:  # launched again while it waits or runs
                already[i] = entry["job_id"]
                waits_for.append("")
                continue
            dep = ""
            if teacher is not None and not run_finished(Path(teacher)):  # trained to the end and evaluated
                t_entry = recorded.get(teacher)
                if t_entry is not None and t_entry["job_id"] in queued:
                    dep = f"afterok:{t_entry['job_id']}"
                else:
                    raise ConfigError(f"{run_dir} learns from the teacher {teacher}, which has not finished (no "
                                      f"final evaluation) and is not queued; submit or finish its stage first "
                                      f"(python -m blinddex.sweep ... does both stages)")
            waits_for.append(dep)
            groups.setdefault(dep, []).append(i)
        if len(sizes) > 1:  # the request comes from the launch's config, which a swept key does not change
            raise ConfigError("this multirun sweeps a key the Slurm request follows (device, env.nthread, "
                              "env.num_envs, eval.episodes / max_envs): its jobs would need different sizes; "
                              "launch each size separately")
        executor = submitit.AutoExecutor(folder=params["submitit_folder"], cluster="slurm",
                                         slurm_max_num_timeout=params.get("max_num_timeout", 0))
        from hydra_plugins.hydra_submitit_launcher.config import BaseQueueConf

        base_keys = set(OmegaConf.structured(BaseQueueConf).keys())
        skip = {"submitit_folder", "max_num_timeout"}
        sbatch = {(k if k in base_keys else f"slurm_{k}"): v for k, v in params.items() if k not in skip}
        extra = dict(sbatch.pop("slurm_additional_parameters", None) or {})
        sweep_dir.mkdir(parents=True, exist_ok=True)

        jobs: list[Any] = [None] * len(job_overrides)
        for i, job_id in already.items():
            jobs[i] = submitit.SlurmJob(folder=params["submitit_folder"], job_id=job_id)
            print(f"job {job_id}: {os.path.relpath(dirs[i], sweep_dir)} is already queued or running; not "
                  f"submitted again", flush=True)
        for dep, indices in groups.items():
            more = {**extra, **({"dependency": dep, "kill-on-invalid-dep": "yes"} if dep else {})}
            executor.update_parameters(**sbatch, slurm_additional_parameters=more)
            args = [(list(job_overrides[i]), "hydra.sweep.dir", initial_job_idx + i, f"job_id_for_{initial_job_idx + i}",
                     Singleton.get_state()) for i in indices]
            submitted = executor.map_array(self, *zip(*args))
            now = time.strftime("%Y-%m-%dT%H:%M:%S")
            record_jobs(sweep_dir, [{"run_dir": dirs[i], "job_id": j.job_id, "after": dep, "time": now}
                                    for i, j in zip(indices, submitted)])  # each group as soon as it is queued
            for i, job in zip(indices, submitted):
                jobs[i] = job
                rel = os.path.relpath(dirs[i], sweep_dir)
                print(f"submitted job {job.job_id}: {rel} [{' '.join(filter_overrides(job_overrides[i]))}]"
                      + (f" (after {dep.split(':', 1)[1]}: its teacher)" if dep else ""), flush=True)
        print(f"job logs: {sweep_dir / '.submitit'}/<job id>/; each run's own log: <run dir>/train.log", flush=True)

        if not self.wait:
            time.sleep(min(self.poll_s, 3.0))
            self._report(jobs, dirs, sweep_dir, {})
            print("not waiting (hydra.launcher.wait=false): follow them with squeue / sacct", flush=True)
            return [JobReturn(overrides=list(o), status=JobStatus.COMPLETED, _return_value=None, task_name="train")
                    for o in job_overrides]
        seen: dict[str, tuple[str, str]] = {}
        finished: set[str] = set()
        while len(finished) < len(jobs):
            self._report(jobs, dirs, sweep_dir, seen)
            for j, d in zip(jobs, dirs):
                if j.job_id not in finished and j.done():
                    finished.add(j.job_id)
                    for _ in range(10):  # the result file lands a moment before Slurm records the end
                        state = accounted_state(j.job_id)
                        if state and state not in ("RUNNING", "PENDING", "COMPLETING"):
                            break
                        time.sleep(1)
                    print(f"job {j.job_id} {os.path.relpath(d, sweep_dir)}: finished ({state})", flush=True)
            if len(finished) < len(jobs):
                time.sleep(self.poll_s)
        return [j.results()[0] for j in jobs]

    def _report(self, jobs, dirs, sweep_dir: Path, seen: dict[str, tuple[str, str]]) -> None:
        """Print each job's state and Slurm's reason when they change; cancel and refuse hopeless ones."""
        states = queue_states([j.job_id for j in jobs])
        hopeless = []
        for j, d in zip(jobs, dirs):
            st = states.get(j.job_id)
            if st is None or seen.get(j.job_id) == st:
                continue
            seen[j.job_id] = st
            print(f"job {j.job_id} {os.path.relpath(d, sweep_dir)}: {st[0]}" + (f" ({st[1]})" if st[1] not in
                  ("None", "") else ""), flush=True)
            if is_hopeless(*st):
                hopeless.append((j, d, st[1]))
        if hopeless:
            subprocess.run(["scancel", *[j.job_id for j, _, _ in hopeless]], capture_output=True)
            j, d, reason = hopeless[0]
            raise ConfigError(f"Slurm can never start job {j.job_id} ({os.path.relpath(d, sweep_dir)}): pending with "
                              f"reason {reason}; cancelled {len(hopeless)} such job(s): {_blocking_knob(reason)}")
