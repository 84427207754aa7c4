"""Slurm, end to end, against Slurm itself (a one-node cluster: `sudo scripts/slurm_cluster.sh up`; CI stands it
up). Skipped where no Slurm answers. The unit tests of the sizing, the partition check and the pending reasons
run everywhere."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import REPO

from blinddex import slurm as S
from blinddex.errors import ConfigError


def test_request_follows_the_run():
    assert S.gpus_for("cuda") == 1 and S.gpus_for("cpu") == S.gpus_for("auto") == 0
    assert S.gpus_for("cuda:1") == 2  # the job must see GPUs 0 and 1 to use cuda:1
    assert S.cpus_for(4) == 4 and S.cpus_for(0) == S.DEFAULT_CPUS
    assert S.memory_gb(8) == S.MEMORY_MIN_GB  # a smoke run
    # 4096 envs: 1.5 x (0.4 + 4096 x 1.25e-3) = 8.28 -> 9 GB; evaluation rounds of 4096 envs count the same
    assert S.memory_gb(4096) == 9 and S.memory_gb(256, 4096, 4096) == 9 and S.memory_gb(256, 4096, 256) == 2
    assert S.memory_gb(8192) > S.memory_gb(4096)


def _launcher(*overrides: str) -> dict:
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from blinddex.config import CONF_DIR, register_schemas

    register_schemas()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("train", ["hydra/launcher=slurm", *overrides], return_hydra_config=True)
    return {k: OmegaConf.select(cfg, f"hydra.launcher.{k}") for k in ("gpus_per_node", "cpus_per_task", "mem_gb",
                                                                      "wait", "_target_")}


def test_launcher_config_resolves_from_the_run():
    got = _launcher("device=cuda", "env.nthread=6", "env.num_envs=4096")
    assert (got["gpus_per_node"], got["cpus_per_task"], got["mem_gb"]) == (1, 6, 9)
    assert got["wait"] is True and got["_target_"].startswith("hydra_plugins.")
    got = _launcher("device=cpu", "scale=quick")  # 256 envs, 128 evaluation episodes
    assert (got["gpus_per_node"], got["cpus_per_task"], got["mem_gb"]) == (0, 16, 2)
    assert _launcher("device=auto")["gpus_per_node"] == 0  # a CPU job: auto resolves to cpu there


def test_time_limits_and_partition_check():
    assert S.parse_minutes("infinite") == float("inf")
    assert S.parse_minutes("30") == 30 and S.parse_minutes("2:00:00") == 120 and S.parse_minutes("1-00:30:00") == 1470
    kinds = [{"cpus": 8, "memory_mb": 32000, "gpus": 0, "minutes": 600.0}]
    ok = {"cpus_per_task": 8, "tasks_per_node": 1, "mem_gb": 31, "gpus_per_node": 0, "timeout_min": 600}
    S.check_request(ok, kinds, "cpu")
    for change, fragment in (({"cpus_per_task": 16}, "set env.nthread=8"),
                             ({"mem_gb": 64}, "hydra.launcher.mem_gb=64 GB"),
                             ({"gpus_per_node": 1}, "device=cpu"),
                             ({"timeout_min": 1440}, "time limit (600 min)")):
        with pytest.raises(ConfigError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
            S.check_request({**ok, **change}, kinds, "cpu")
    assert S.is_hopeless("PENDING", "PartitionConfig") and not S.is_hopeless("PENDING", "Resources")
    assert not S.is_hopeless("RUNNING", "None")


def test_job_records_keep_the_latest_submission(tmp_path):
    S.record_jobs(tmp_path, [{"run_dir": "/r/a", "job_id": "1_0"}, {"run_dir": "/r/b", "job_id": "1_1"}])
    S.record_jobs(tmp_path, [{"run_dir": "/r/a", "job_id": "7_0"}])
    (tmp_path / ".submitit" / "jobs.jsonl").open("a").write("{broken\n")
    got = S.recorded_jobs(tmp_path)
    assert got["/r/a"]["job_id"] == "7_0" and got["/r/b"]["job_id"] == "1_1"


# ------------------------------------------------------------------------------------ against Slurm itself
def _slurm_up() -> bool:
    if shutil.which("sinfo") is None:
        return False
    out = subprocess.run(["sinfo", "-h", "-o", "%t"], capture_output=True, text=True)
    return out.returncode == 0 and any(s in out.stdout for s in ("idle", "mix", "alloc"))


def slurm(test):
    """The Slurm tier (`pytest -m slurm`, .ci/run after the default suite): skipped where no Slurm answers."""
    skip = pytest.mark.skipif(not _slurm_up(), reason="no Slurm cluster answers (sudo scripts/slurm_cluster.sh up)")
    return pytest.mark.slurm(skip(test))
SMOKE = ("scale=smoke", "logger=none", "env.nthread=1", "eval.episodes=4", "hydra.launcher.poll_s=2")


def _py(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True, timeout=timeout)


def _sacct(job: str) -> dict[str, str]:
    out = subprocess.run(["sacct", "-n", "-X", "-P", "-j", job, "-o", "JobID,State,Start,End"],
                         capture_output=True, text=True).stdout
    rows = [line.split("|") for line in out.splitlines() if line.strip()]
    return {"state": rows[-1][1], "start": rows[-1][2], "end": rows[-1][3]} if rows else {"state": "?"}


def _wait_jobs(jobs: list[str], timeout: float = 600) -> dict[str, dict[str, str]]:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        states = {j: _sacct(j) for j in jobs}
        if all(s["state"] in ("COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "OUT_OF_MEMORY")
               or s["state"].startswith("CANCELLED") for s in states.values()):
            return states
        time.sleep(3)
    raise AssertionError(f"jobs not finished after {timeout} s: {states}")


def _job_ids(stdout: str) -> dict[str, str]:
    """run (task/variant/seedN) -> job id, from the launcher's "submitted job ..." lines."""
    out = {}
    for line in stdout.splitlines():
        if line.startswith("submitted job "):
            job, run = line[len("submitted job "):].split(":", 1)
            out[run.split()[0]] = job
    return out


@slurm
def test_two_stage_sweep_submits_everything_and_exits(tmp_path):
    """Teachers and students submitted at once, students after their own teacher's job; the client exits right
    after submitting; every run ends with eval.json and a train.log with its progress."""
    root = tmp_path / "runs"
    t0 = time.monotonic()
    # every job is submitted held (sbatch --hold): the teachers are surely queued when the students are submitted,
    # and still queued when the sweep is launched again; the test releases them (scontrol release) after that
    proc = _py("blinddex.sweep", str(REPO / "sweeps" / "football.yaml"), "hydra/launcher=slurm", "seeds=0-1",
               "variants=privileged,distilled", f"runs_root={root}", *SMOKE,
               "+hydra.launcher.additional_parameters.hold=true", cwd=tmp_path)
    client_s = time.monotonic() - t0
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    ids = _job_ids(proc.stdout)
    runs = {f"football/{v}/seed{s}" for v in ("privileged", "distilled") for s in (0, 1)}
    assert set(ids) == runs, proc.stdout
    assert ids["football/privileged/seed0"].endswith("_0")  # the teachers went as one array (pending: J_[0-1])
    for seed in (0, 1):  # each student after its own teacher's array task
        assert f"football/distilled/seed{seed} [" in proc.stdout
        student_line = next(line for line in proc.stdout.splitlines() if f"football/distilled/seed{seed} [" in line)
        assert student_line.endswith(f"(after {ids[f'football/privileged/seed{seed}']}: its teacher)")
    # launched again while they wait: nothing is submitted twice
    again = _py("blinddex.sweep", str(REPO / "sweeps" / "football.yaml"), "hydra/launcher=slurm", "seeds=0-1",
                "variants=privileged,distilled", f"runs_root={root}", *SMOKE,
                "+hydra.launcher.additional_parameters.hold=true", cwd=tmp_path)
    assert again.returncode == 0 and "submitted job" not in again.stdout, again.stdout + again.stderr
    assert again.stdout.count("is already queued or running; not submitted again") == 4
    assert not any(s["state"] not in ("PENDING", "?") for s in map(_sacct, ids.values()))  # held until now
    subprocess.run(["scontrol", "release", *sorted({j.split("_")[0] for j in ids.values()})], check=True)
    states = _wait_jobs(list(ids.values()))
    print(proc.stdout, client_s, states)
    assert all(s["state"] == "COMPLETED" for s in states.values()), states
    for seed in (0, 1):
        teacher, student = states[ids[f"football/privileged/seed{seed}"]], states[ids[f"football/distilled/seed{seed}"]]
        assert student["start"] >= teacher["end"]  # ISO times: the dependency held
    for run in ids:
        run_dir = root / run
        assert json.loads((run_dir / "eval.json").read_text())["episodes"] == 4
        log = (run_dir / "train.log").read_text()
        assert "it 2/2" in log and "evaluation (4 episodes)" in log and "Slurm job" in log
    assert client_s < 120  # it did not wait for the jobs (each takes about a minute here)


@slurm
def test_usr2_requeues_and_resumes_with_contiguous_metrics(tmp_path):
    root = tmp_path / "runs"
    proc = _py("blinddex.train", "-m", "hydra/launcher=slurm", "hydra.launcher.wait=false", "task=locomotion",
               "train.iterations=300", "train.checkpoint_every=1000", f"runs_root={root}", *SMOKE, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    (job,) = _job_ids(proc.stdout).values()
    run_dir = root / "locomotion" / "imu_pe" / "seed0"
    metrics = run_dir / "metrics.jsonl"
    t0 = time.monotonic()
    while not (metrics.is_file() and len(metrics.read_text().splitlines()) >= 20):
        assert time.monotonic() - t0 < 300, f"the job did not start: {_sacct(job)}"
        time.sleep(1)
    subprocess.run(["scancel", f"--signal={signal.SIGUSR2.name[3:]}", job], check=True)
    states = _wait_jobs([job])
    assert states[job]["state"] == "COMPLETED", states
    rows = [json.loads(line)["iteration"] for line in metrics.read_text().splitlines()]
    assert rows == list(range(1, 301))  # requeued, resumed from its checkpoint, nothing lost or repeated
    log = (run_dir / "train.log").read_text()
    assert "signal 12: checkpointed iteration" in log and "requeues the job" in log
    assert "resuming" in log and "restart 1" in log and "evaluation (4 episodes)" in log
    assert (run_dir / "eval.json").is_file()


@slurm
def test_oversized_request_is_refused_in_one_line_and_submits_nothing(tmp_path):
    before = subprocess.run(["squeue", "-h"], capture_output=True, text=True).stdout
    proc = _py("blinddex.train", "-m", "hydra/launcher=slurm", "task=locomotion", "env.nthread=512",
               f"runs_root={tmp_path / 'runs'}", *SMOKE[:2], cwd=tmp_path)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and "asks for 512 CPUs" in err[0] and "set env.nthread=" in err[0], proc.stderr
    assert subprocess.run(["squeue", "-h"], capture_output=True, text=True).stdout == before
    assert not (tmp_path / "runs" / "locomotion").exists()
