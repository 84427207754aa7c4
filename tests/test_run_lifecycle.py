"""Runs that finish what they start (issue 37): an evaluation never marks an unfinished run done, a resume finds
its run however its directory is spelled, Ctrl-C is a clean stop, a full disk is one line, and a refused
evaluation is refused before its work and leaves nothing behind.

Every command runs in this process (`conftest.call`) on tiny smoke runs; signals are real signals sent to this
process from inside the training loop (`Progress.line`), and a full disk is an OSError(ENOSPC) from the write.
"""

from __future__ import annotations

import errno
import json
import os
import signal
from pathlib import Path

import pytest
import torch
import yaml
from conftest import REPO, assert_clean_error, call, compose_train, run

from blinddex import runs

SMOKE = ["scale=smoke", "logger=none", "eval.episodes=2"]
RUN = Path("locomotion") / "imu_pe" / "seed0"


def _train(root: Path, *overrides: str, cwd: Path | None = None):
    return call("blinddex.train", *SMOKE, f"runs_root={root}", *overrides, cwd=cwd or root)


def _iterations(run_dir: Path) -> list[int]:
    return [json.loads(line)["iteration"] for line in (run_dir / "metrics.jsonl").read_text().splitlines()]


def _ckpt_iteration(run_dir: Path) -> int:
    return torch.load(run_dir / "checkpoint.pt", weights_only=False)["iteration"]


def _signal_at(monkeypatch, iteration: int, *signals: int) -> None:
    """Send `signals` to this process when the progress line of `iteration` is printed (inside the loop)."""
    line = runs.Progress.line

    def sending(self, it, fps, fields):
        text = line(self, it, fps, fields)
        if it == iteration:
            for sig in signals:
                os.kill(os.getpid(), sig)
        return text

    monkeypatch.setattr(runs.Progress, "line", sending)


# ---------------------------------------------------------------------------- 1: finished means trained + evaluated
def test_an_evaluation_of_an_unfinished_run_does_not_finish_it(tmp_path, monkeypatch):
    """The issue's commands: a preempted run, `evaluate` on it, the same train command again -- it resumes and
    completes; tables leaves the mid-run evaluation out; only the training's final evaluation finishes it."""
    run_dir = tmp_path / RUN
    args = ["train.iterations=6", "train.checkpoint_every=2"]
    with monkeypatch.context() as m:
        _signal_at(m, 3, signal.SIGTERM)
        stopped = _train(tmp_path, *args)
    assert stopped.returncode == 128 + signal.SIGTERM, stopped.stderr[-2000:]
    assert _ckpt_iteration(run_dir) == 3 and not runs.run_finished(run_dir)

    evaluation = call("blinddex.evaluate", f"run={run_dir}", "episodes=2", cwd=tmp_path)
    assert evaluation.returncode == 0, evaluation.stderr[-2000:]
    assert "is not finished (its checkpoint is at iteration 3 of 6)" in evaluation.stdout
    ev = json.loads((run_dir / "eval.json").read_text())
    assert (ev["iteration"], ev["iterations"], ev["run_finished"], ev["written_by"]) == (3, 6, False, "evaluate")
    assert not runs.run_finished(run_dir)  # what train, a Slurm requeue and a sweep relaunch decide by

    table = call("blinddex.tables", str(tmp_path), cwd=tmp_path)
    assert table.returncode == 0, table.stderr
    assert "ours: no runs" in table.stdout  # not counted as a seed
    assert "unfinished run, not counted (its eval.json evaluates iteration 3 of 6" in table.stdout
    assert str(run_dir) in table.stdout

    again = _train(tmp_path, *args)
    assert again.returncode == 0, again.stderr[-2000:]
    assert "already finished" not in again.stdout
    assert "is not finished: its eval.json evaluates iteration 3 of 6" in again.stdout
    assert f"resuming {run_dir} from iteration 3" in again.stdout
    assert _iterations(run_dir) == [1, 2, 3, 4, 5, 6]
    ev = json.loads((run_dir / "eval.json").read_text())
    assert (ev["iteration"], ev["iterations"], ev["run_finished"], ev["written_by"]) == (6, 6, True, "train")
    assert runs.run_finished(run_dir)
    assert "already finished" in _train(tmp_path, *args).stdout
    # a finished run asked for more iterations (a key that may change on a resume) is extended, not skipped
    assert runs.run_finished(run_dir, 6) and not runs.run_finished(run_dir, 8)
    longer = _train(tmp_path, "train.iterations=8", "train.checkpoint_every=2")
    assert longer.returncode == 0, longer.stderr[-2000:]
    assert "finished at iteration 6; train.iterations=8 extends it" in longer.stdout
    assert _iterations(run_dir) == [1, 2, 3, 4, 5, 6, 7, 8]
    ev = json.loads((run_dir / "eval.json").read_text())
    assert (ev["iteration"], ev["iterations"], ev["run_finished"]) == (8, 8, True)


def test_run_finished_reads_older_eval_files_by_their_iteration(tmp_path):
    """eval.json files from before `run_finished` was written count by their iteration against the config's
    train.iterations; with neither (a bare results tree) they count as finished, as they always did."""
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    assert not runs.run_finished(run_dir)  # no eval.json
    (run_dir / "eval.json").write_text("{not json")
    assert not runs.run_finished(run_dir)  # unreadable: the final evaluation is redone
    (run_dir / "eval.json").write_text(json.dumps({"iteration": 9, "metrics": {}}))
    assert runs.run_finished(run_dir)  # nothing tells otherwise
    (run_dir / "config.yaml").write_text(yaml.safe_dump({"train": {"iterations": 30}}))
    assert not runs.run_finished(run_dir)
    (run_dir / "eval.json").write_text(json.dumps({"iteration": 30, "metrics": {}}))
    assert runs.run_finished(run_dir)
    (run_dir / "eval.json").write_text(json.dumps({"iteration": 30, "run_finished": False, "metrics": {}}))
    assert not runs.run_finished(run_dir)  # its own record wins


# ---------------------------------------------------------------------------- 2: where a run lives is not its config
def test_a_resume_finds_its_run_however_the_directory_is_spelled(tmp_path):
    first = _train(Path("rel"), "train.iterations=1", "eval.enabled=false", cwd=tmp_path)
    assert first.returncode == 0, first.stderr[-2000:]
    run_dir = tmp_path / "rel" / RUN
    (run_dir / ".checkpoint.pt.tmp4242").write_bytes(b"left by a killed writer")
    spellings = [
        (f"runs_root={tmp_path}/rel/", "train.iterations=2"),  # absolute, with a trailing '/'
        (f"run_dir={run_dir}", "train.iterations=3"),  # the run directory itself
    ]
    said = []
    for where, iterations in spellings:
        proc = call("blinddex.train", *SMOKE, where, iterations, "eval.enabled=false", cwd=tmp_path)
        assert proc.returncode == 0, (where, proc.stderr[-2000:])
        assert "another config" not in proc.stderr and "resuming" in proc.stdout, where
        said.append(proc.stdout)
    # item 8: what a killed writer left is removed on the next start, and train.log says so too
    assert not (run_dir / ".checkpoint.pt.tmp4242").exists()
    assert "removed temporary files a killed process left" in said[0]
    assert ".checkpoint.pt.tmp4242" in (run_dir / "train.log").read_text()
    (tmp_path / "rel").rename(tmp_path / "moved")  # the whole runs directory moved
    proc = _train(tmp_path / "moved", "train.iterations=4", "eval.enabled=false")
    assert proc.returncode == 0, proc.stderr[-2000:]
    moved = tmp_path / "moved" / RUN
    assert _iterations(moved) == [1, 2, 3, 4]
    history = yaml.safe_load((moved / "config.yaml").read_text())["history"]
    # only real changes are recorded: the iterations, and the move (not a respelling of the same place)
    assert [sorted(h["changed"]) for h in history] == [
        ["train.iterations"], ["runs_root", "train.iterations"], ["run_dir", "runs_root", "train.iterations"]]


def test_a_different_location_is_never_a_config_difference():
    old = compose_train("runs_root=runs")
    new = {**old, "run_dir": "/elsewhere/locomotion/imu_pe/seed0/", "runs_root": "/elsewhere/"}
    assert runs.config_differences(old, new) == []
    assert runs.config_differences(old, {**new, "algo": {**old["algo"], "lr": 2e-3}}) == ["algo.lr"]


# ---------------------------------------------------------------------------- 3: Ctrl-C
@pytest.fixture
def terminal_sigint():
    """SIGINT as a terminal's foreground process has it (Python's KeyboardInterrupt), also where the tests run
    as a shell's background job, which starts with SIGINT ignored (and training then leaves it ignored)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.mark.usefixtures("terminal_sigint")
def test_ctrl_c_checkpoints_at_the_iteration_and_a_second_one_stops_at_once(tmp_path, monkeypatch):
    run_dir = tmp_path / RUN
    args = ["train.iterations=4", "train.checkpoint_every=2", "eval.enabled=false"]
    with monkeypatch.context() as m:  # the first Ctrl-C: as SIGTERM, the iteration's checkpoint and exit 130
        _signal_at(m, 1, signal.SIGINT)
        first = _train(tmp_path, *args)
    assert first.returncode == 130, first.stderr[-2000:]
    assert "Traceback" not in first.stderr and "KeyboardInterrupt" not in first.stderr + first.stdout
    assert "signal 2 (Ctrl-C): checkpointed iteration 1; stopping" in first.stdout
    assert _ckpt_iteration(run_dir) == 1 and _iterations(run_dir) == [1]

    with monkeypatch.context() as m:  # two: the run stops inside the iteration, the last checkpoint stays valid
        _signal_at(m, 3, signal.SIGINT, signal.SIGINT)
        second = _train(tmp_path, *args)
    assert second.returncode == 130
    assert_clean_error(second, "interrupted: a second Ctrl-C stopped the run at once",
                       f"{run_dir / 'checkpoint.pt'} (iteration 2) is kept")
    assert _ckpt_iteration(run_dir) == 2
    assert "a second Ctrl-C stopped the run at once" in (run_dir / "train.log").read_text()

    done = _train(tmp_path, *args)
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"resuming {run_dir} from iteration 2" in done.stdout
    assert _iterations(run_dir) == [1, 2, 3, 4]


@pytest.mark.usefixtures("terminal_sigint")
def test_ctrl_c_during_an_evaluation_is_one_line_and_writes_nothing(tmp_path, monkeypatch, smoke_runs):
    from blinddex import evaluate

    run_dir = smoke_runs.copy(smoke_runs("locomotion", "imu_pe"), tmp_path / "run")
    (run_dir / "eval.json").unlink()
    (run_dir / ".lock").unlink(missing_ok=True)

    def interrupted(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # Python's own handler: KeyboardInterrupt where the evaluation is
        raise AssertionError("SIGINT was not delivered")

    monkeypatch.setattr(evaluate, "run_episodes", interrupted)
    proc = call("blinddex.evaluate", f"run={run_dir}", "episodes=2", cwd=tmp_path)
    assert proc.returncode == 130
    assert_clean_error(proc, "interrupted (Ctrl-C): the evaluation stopped before writing anything")
    assert not (run_dir / "eval.json").exists() and not (run_dir / ".lock").exists()


@pytest.mark.usefixtures("terminal_sigint")
def test_a_ctrl_c_while_files_are_written_waits_for_the_end_of_the_block():
    written = []
    with pytest.raises(KeyboardInterrupt):
        with runs.hold_interrupts():
            os.kill(os.getpid(), signal.SIGINT)
            written.append("eval_steps.npz")
            written.append("eval.json")
    assert written == ["eval_steps.npz", "eval.json"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


# ---------------------------------------------------------------------------- 4: a full disk
ENOSPC = OSError(errno.ENOSPC, "No space left on device")


def _full_disk_at(monkeypatch, name: str, after: int = 0) -> None:
    """Renaming a finished temporary file onto `name` fails with ENOSPC, after `after` successful ones."""
    replace, seen = os.replace, []

    def full(src, dst, *args, **kwargs):
        if Path(dst).name == name:
            seen.append(dst)
            if len(seen) > after:
                raise ENOSPC
        return replace(src, dst, *args, **kwargs)

    monkeypatch.setattr(runs.os, "replace", full)


def test_a_full_disk_at_the_first_write_is_one_line(tmp_path, monkeypatch):
    _full_disk_at(monkeypatch, "config.yaml")
    proc = _train(tmp_path, "train.iterations=2")
    assert proc.returncode == 2
    assert_clean_error(proc, f"cannot write {tmp_path / RUN / 'config.yaml'}: No space left on device (errno ENOSPC;",
                       "free on its file system", "no checkpoint had been written yet")
    assert not [p for p in (tmp_path / RUN).iterdir() if ".tmp" in p.name]


def test_a_full_disk_at_the_lock_file_leaves_no_directory(tmp_path, monkeypatch):
    def full(fd, data, offset):
        raise ENOSPC

    monkeypatch.setattr(runs.os, "pwrite", full)
    proc = _train(tmp_path / "runs", "train.iterations=2", cwd=tmp_path)
    assert proc.returncode == 2
    assert_clean_error(proc, f"cannot write {tmp_path / 'runs' / RUN / '.lock'}: No space left on device")
    assert not (tmp_path / "runs").exists()


def test_a_full_disk_at_a_checkpoint_keeps_the_last_one(tmp_path, monkeypatch):
    run_dir = tmp_path / RUN
    with monkeypatch.context() as m:
        _full_disk_at(m, "checkpoint.pt", after=1)  # iteration 2's goes, iteration 4's does not
        proc = _train(tmp_path, "train.iterations=4", "train.checkpoint_every=2")
    assert proc.returncode == 2
    assert_clean_error(proc, "cannot write", "checkpoint.pt", "free on its file system",
                       f"{run_dir / 'checkpoint.pt'} (iteration 2) is kept", "start the same command again to resume")
    assert _ckpt_iteration(run_dir) == 2 and not (run_dir / "eval.json").exists()
    assert not [p for p in run_dir.iterdir() if ".tmp" in p.name]

    # the resume's first write: metrics.jsonl cut back to the checkpoint
    # (config.yaml's own write is the first write's test; the resume rewrites it the same way)
    before = {name: (run_dir / name).read_bytes() for name in ("metrics.jsonl",)}
    for name in before:
        with monkeypatch.context() as m:
            _full_disk_at(m, name)
            proc = _train(tmp_path, "train.iterations=4", "train.checkpoint_every=2")
        assert proc.returncode == 2
        assert_clean_error(proc, f"cannot write {run_dir / name}", "(iteration 2) is kept")
        assert (run_dir / name).read_bytes() == before[name]

    with monkeypatch.context() as m:  # the final evaluation's eval.json
        _full_disk_at(m, "eval.json")
        proc = _train(tmp_path, "train.iterations=4", "train.checkpoint_every=2")
    assert_clean_error(proc, f"cannot write {run_dir / 'eval.json'}", "(iteration 4) is kept")
    assert not (run_dir / "eval.json").exists() and _ckpt_iteration(run_dir) == 4 and not runs.run_finished(run_dir)


def test_a_full_disk_while_appending_metrics_is_one_line(tmp_path, monkeypatch):
    real_open = open

    class Full:
        def __init__(self, f):
            self.f = f

        def write(self, text):
            raise ENOSPC

        def __getattr__(self, name):
            return getattr(self.f, name)

    def opening(path, *args, **kwargs):
        f = real_open(path, *args, **kwargs)
        return Full(f) if Path(path).name == "metrics.jsonl" else f

    monkeypatch.setattr(runs, "open", opening, raising=False)
    proc = _train(tmp_path, "train.iterations=2")
    assert proc.returncode == 2
    assert_clean_error(proc, f"cannot write {tmp_path / RUN / 'metrics.jsonl'}", "free on its file system")


def test_a_full_disk_at_eval_json_of_evaluate_is_one_line(tmp_path, monkeypatch, smoke_runs):
    run_dir = smoke_runs.copy(smoke_runs("locomotion", "imu_pe"), tmp_path / "run")
    before = (run_dir / "eval.json").read_bytes()
    _full_disk_at(monkeypatch, "eval.json")
    proc = call("blinddex.evaluate", f"run={run_dir}", "episodes=2", cwd=tmp_path)
    assert proc.returncode == 2
    assert_clean_error(proc, f"cannot write {run_dir / 'eval.json'}", "free on its file system")
    assert (run_dir / "eval.json").read_bytes() == before


# ---------------------------------------------------------------------------- 6, 8: evaluate refuses before its work
@pytest.fixture
def unevaluated(tmp_path, smoke_runs) -> Path:
    """A private copy of a smoke run without eval.json and without a lock file."""
    run_dir = smoke_runs.copy(smoke_runs("locomotion", "imu_pe"), tmp_path / "run")
    (run_dir / "eval.json").unlink()
    (run_dir / ".lock").unlink(missing_ok=True)
    return run_dir


def _no_work(monkeypatch):
    from blinddex import evaluate

    def ran(*args, **kwargs):
        raise AssertionError("the evaluation ran before the refusal")

    monkeypatch.setattr(evaluate, "run_episodes", ran)


def _corrupt(key: str, value):
    def edit(cfg):
        if value is None:
            del cfg[key]
        else:
            cfg["task"][key] = value
    return edit


@pytest.mark.parametrize("args, edit, fragments", [
    (["out=/nonexistent/dir/eval.json"], None, ["out=/nonexistent/dir/eval.json", "/nonexistent/dir does not exist"]),
    (["out={run}"], None, ["is a directory"]),
    ([], _corrupt("robot", None), ["config.yaml is corrupt", "no robot section"]),
    ([], _corrupt("episode_s", "abc"), ["config.yaml does not describe an environment", "abc"]),
    (["checkpoint={run}/nothing.pt"], None, ["checkpoint not found"]),
], ids=["out-dir-missing", "out-is-dir", "no-robot", "episode_s-abc", "no-checkpoint"])
def test_a_refused_evaluation_is_one_line_and_leaves_nothing(unevaluated, monkeypatch, args, edit, fragments):
    run_dir = unevaluated
    if edit is not None:
        cfg = yaml.safe_load((run_dir / "config.yaml").read_text())
        edit(cfg)
        (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg))
    else:
        _no_work(monkeypatch)
    before = sorted(p.name for p in run_dir.iterdir())
    proc = call("blinddex.evaluate", f"run={run_dir}", "episodes=2", *(a.format(run=run_dir) for a in args),
                cwd=run_dir.parent)
    assert proc.returncode == 2
    assert_clean_error(proc, *fragments)
    assert sorted(p.name for p in run_dir.iterdir()) == before  # no .lock, no eval.json


def test_an_evaluation_into_a_read_only_run_directory_is_refused_before_its_work(unevaluated, monkeypatch):
    """A read-only run directory (probed by creating a file: root's permission bits would not stop it, a
    read-only file system does) is refused in one line before the evaluation runs."""
    real_open = os.open

    def read_only(path, flags, *args, **kwargs):
        if flags & os.O_CREAT and Path(path).parent == unevaluated:
            raise OSError(errno.EROFS, "Read-only file system")
        return real_open(path, flags, *args, **kwargs)

    _no_work(monkeypatch)
    monkeypatch.setattr(runs.os, "open", read_only)
    proc = call("blinddex.evaluate", f"run={unevaluated}", "episodes=2", cwd=unevaluated.parent)
    monkeypatch.undo()
    assert proc.returncode == 2
    assert_clean_error(proc, f"run directory {unevaluated} is not writable (Read-only file system)")
    assert not (unevaluated / ".lock").exists() and not (unevaluated / "eval.json").exists()


# ---------------------------------------------------------------------------- 7: tables whatever the locale
def test_tables_reads_its_files_and_prints_in_any_locale(monkeypatch):
    """`LC_ALL=C PYTHONUTF8=0`: files are read as UTF-8 (paper_tables.yaml has non-ASCII), and the ASCII
    stdout gets '+-' for '±' (a fresh interpreter: the locale is read when it starts)."""
    for key, value in {"LC_ALL": "C", "PYTHONUTF8": "0", "PYTHONIOENCODING": "ascii"}.items():
        monkeypatch.setenv(key, value)
    proc = run("blinddex.tables", "docs/results", cwd=REPO)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "mean +- std" in proc.stdout and "| +IMU+PE |" in proc.stdout



def test_train_log_drops_a_record_only_for_a_full_disk(tmp_path, capsys):
    """train.log's handler drops a record it cannot write because of the disk without logging's traceback, and
    still reports a broken record (a bad format string) as logging does."""
    import logging

    handler = runs._QuietFileHandler(tmp_path / "train.log")
    record = logging.LogRecord("blinddex", logging.INFO, __file__, 1, "x", None, None)
    try:
        raise OSError(errno.ENOSPC, "No space left on device")
    except OSError:
        handler.handleError(record)
    assert "Logging error" not in capsys.readouterr().err
    try:
        raise TypeError("not all arguments converted during string formatting")
    except TypeError:
        handler.handleError(record)
    assert "Logging error" in capsys.readouterr().err
    handler.close()
