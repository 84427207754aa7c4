"""Run directories: resolved config, git commit, metrics log, atomic writes, console progress, and the one rule
of when a run is finished (`run_finished`)."""

from __future__ import annotations

import collections
import contextlib
import copy
import errno
import fcntl
import json
import logging
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Mapping

import yaml

from blinddex.errors import BlindDexError

log = logging.getLogger(__name__)


# ---------------------------------------------------------------------------- a full disk is one line
class WriteError(BlindDexError, OSError):
    """A file of a run could not be written: the disk (or the quota) is full, the file system is read-only, or
    the directory is not writable. One line naming the path and the free space (an OSError too, so that code
    catching OSError still does)."""


# errors a write meets when storage refuses it (not a program error): reported in one line, exit status 2
STORAGE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EFBIG}


def _free_space(path: Path) -> str:
    """The free space of the file system `path` (or its nearest existing ancestor) is on, e.g. '0 B' or '1.2 GB'."""
    probe = Path(path).absolute()
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    try:
        free = float(shutil.disk_usage(probe).free)
    except OSError:
        return "unknown"
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if free < 1000 or unit == "TB":
            return f"{free:.0f} {unit}" if unit == "B" else f"{free:.1f} {unit}"
        free /= 1000
    return "unknown"  # not reached


def write_error(path: Path, exc: OSError) -> WriteError:
    """The one-line error for `exc` met writing `path`: what the OS said and the space left there."""
    reason = exc.strerror or str(exc)
    return WriteError(f"cannot write {path}: {reason} (errno {errno.errorcode.get(exc.errno, exc.errno)}; "
                      f"{_free_space(path)} free on its file system)")


@contextlib.contextmanager
def writing(path: Path):
    """`with writing(path):` -- a storage error (`STORAGE_ERRNOS`) in the block becomes `write_error(path)`."""
    try:
        yield
    except WriteError:
        raise
    except OSError as exc:
        if exc.errno in STORAGE_ERRNOS:
            raise write_error(path, exc) from None
        raise


def check_writable(directory: Path, what: str) -> None:
    """`directory` exists and a file can be created in it (a real probe: a read-only file system, or a
    directory that root's permission bits would not stop, is found too); one error naming it otherwise. The
    probe file is removed again (and has a temporary file's name, which the next start removes if a kill
    left it)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise BlindDexError(f"{what} {directory} is not a directory")
    probe = directory / f".write-probe.tmp{os.getpid()}"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        return  # a leftover of this pid: creating worked once, the directory is writable
    except OSError as exc:
        raise BlindDexError(f"{what} {directory} is not writable ({exc.strerror or exc}); nothing was "
                            f"written") from None
    os.close(fd)
    probe.unlink(missing_ok=True)


# ---------------------------------------------------------------------------- Ctrl-C between two writes
@contextlib.contextmanager
def hold_interrupts():
    """`with hold_interrupts():` -- a Ctrl-C (SIGINT) in the block is held until the block ends, then raised:
    files written together (eval.json and eval_steps.npz, a config and its run's first files) are all written
    or none. Only on the main thread (elsewhere Python delivers no signals, and the block runs as it is)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if held and previous is not signal.SIG_IGN:
        if callable(previous):
            previous(signal.SIGINT, None)  # Python's default raises KeyboardInterrupt; another handler decides
        else:
            raise KeyboardInterrupt


def git_commit() -> str:
    """The commit of the blinddex source tree, with '-dirty' if it has uncommitted changes, or 'unknown'."""
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10)
        if commit.returncode != 0:
            return "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=10)
        return commit.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def fsync_dir(path: Path) -> None:
    """Make a rename or a new entry in directory `path` durable (where the OS allows opening a directory)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


_TEMP = re.compile(r"^\..+\.tmp\d+$")  # the temporary files of atomic_write_bytes: .<name>.tmp<pid>


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temporary file next to `path`, fsync it, rename it over `path` and fsync the directory:
    readers never see a partial file and a crash keeps either the old file or the new one.

    A full disk, a quota, a read-only file system or a directory that is not writable is a `WriteError` (one
    line naming `path` and the free space) and leaves the old file as it was."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)  # first: the free space the error reports is what is left without it
        if isinstance(exc, OSError) and not isinstance(exc, WriteError) and exc.errno in STORAGE_ERRNOS:
            raise write_error(path, exc) from None
        raise
    fsync_dir(path.parent)


def remove_stale_temps(run_dir: Path) -> list[str]:
    """Delete the temporary files a killed writer left in `run_dir` (call it holding the run's lock: then no
    other process is writing there). Returns their names."""
    removed = []
    for p in run_dir.iterdir() if run_dir.is_dir() else ():
        if p.is_file() and _TEMP.match(p.name):
            p.unlink(missing_ok=True)
            removed.append(p.name)
    return removed


def read_run_config(run_dir: Path, needs: tuple[str, ...] = ()) -> dict[str, Any]:
    """A run directory's config.yaml as a dict (keys added since it was written at the values it trained with:
    `with_added_keys`); a missing, unreadable or corrupt file is one error naming it.
    `needs`: the sections (beside task and variant) the caller builds from (`RUN_SECTIONS`), each a mapping."""
    path = Path(run_dir) / "config.yaml"
    if not path.is_file():
        raise BlindDexError(f"{run_dir} is not a blinddex run directory (no config.yaml)")
    try:
        cfg = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise BlindDexError(f"run config {path} is corrupt or unreadable ({' '.join(str(exc).split())[:160]}); "
                            f"restore it, or pass force=true to start the run over") from None
    if not isinstance(cfg, dict) or not isinstance(cfg.get("task"), dict) or not isinstance(cfg.get("variant"), dict):
        raise BlindDexError(f"run config {path} is corrupt: it is not a blinddex train config (no task / variant "
                            f"section); restore it, or pass force=true to start the run over")
    missing = [k for k in needs if not isinstance(cfg.get(k), dict)]
    if missing:
        raise BlindDexError(f"run config {path} is corrupt: it has no {', '.join(missing)} section (a train config "
                            f"has {', '.join(RUN_SECTIONS)}); restore it from the run's record")
    return with_added_keys(cfg)


# the sections every config.yaml blinddex.train wrote has (since its first runs); an evaluation builds the
# environment and the networks from the first six
RUN_SECTIONS = ("task", "variant", "robot", "env", "algo", "estimator", "train")


# ---------------------------------------------------------------------------- one writer per run directory
class RunLockedError(BlindDexError):
    """Another live process holds the run directory."""


class RunLock:
    """An exclusive lock on a run directory, held by one process for as long as it writes there.

    `<run_dir>/.lock` is locked with flock(2): the OS releases it when the process ends, however it ends
    (kill -9 included), so a lock is never stale. The file records the holder (pid, host, start time) for the
    error message of the next process, which fails at once instead of waiting. Re-entrant within a process
    (training holds it and the final evaluation asks for it again).
    """

    _held: dict[str, "RunLock"] = {}

    def __init__(self, run_dir: Path):
        self.run_dir = Path(run_dir)
        self.key = str(self.run_dir.resolve())
        self._fd: int | None = None
        self._depth = 0
        self.created = False  # this process created `.lock` (it was not there before)

    @classmethod
    def acquire(cls, run_dir: Path) -> "RunLock":
        lock = cls._held.get(str(Path(run_dir).resolve())) or cls(run_dir)
        if lock._depth == 0:
            lock._take()
        lock._depth += 1
        return lock

    def _take(self) -> None:
        path = self.run_dir / ".lock"
        with writing(path):
            self.run_dir.mkdir(parents=True, exist_ok=True)
            self.created = not path.exists()
            try:
                self._open_and_lock(path)
            except OSError:  # a full disk at the holder's record: no half-made lock file stays behind
                if self.created:
                    path.unlink(missing_ok=True)
                raise

    def _open_and_lock(self, path: Path) -> None:
        for _ in range(3):
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = os.read(fd, 4096).decode(errors="replace").strip()
                os.close(fd)
                if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    raise BlindDexError(f"cannot lock run directory {self.run_dir}: {exc}") from None
                who = _describe_holder(holder)
                raise RunLockedError(f"run directory {self.run_dir} is in use by {who}; nothing was changed "
                                     f"(wait for it to end, or choose another seed / runs_root)") from None
            try:  # the file may have been replaced between open and flock: lock the one the path names
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        else:
            raise BlindDexError(f"cannot lock run directory {self.run_dir}: its .lock file keeps changing")
        record = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%d %H:%M:%S")}
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, (json.dumps(record) + "\n").encode(), 0)
        except OSError:
            os.close(fd)
            raise
        self._fd = fd
        RunLock._held[self.key] = self

    def discard_if_unused(self) -> None:
        """Delete the lock file while holding it, if it is all the run directory holds and this process made
        the directory (a refused start): then the directory itself can go (`remove_new_empty_dirs`)."""
        if self._fd is not None and is_new_dir(self.run_dir) and [c.name for c in self.run_dir.iterdir()] == [".lock"]:
            (self.run_dir / ".lock").unlink(missing_ok=True)

    def discard_if_created(self) -> None:
        """Delete the lock file while holding it, if this process created it and holds it once (not inside a
        training's own evaluation): a refused or interrupted evaluation leaves the run directory as it found it.
        A process waiting on the old file sees that the path no longer names it and locks a new one (`_take`)."""
        if self._fd is not None and self.created and self._depth == 1:
            (self.run_dir / ".lock").unlink(missing_ok=True)

    def release(self) -> None:
        self._depth -= 1
        if self._depth > 0 or self._fd is None:
            return
        RunLock._held.pop(self.key, None)
        os.close(self._fd)  # the OS drops the flock with the last descriptor; the file stays (see _take)
        self._fd = None

    def __enter__(self) -> "RunLock":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def run_lock(run_dir: Path) -> RunLock:
    """`with run_lock(run_dir):` -- hold the run directory's lock for the block (see `RunLock`)."""
    return RunLock.acquire(run_dir)


def _describe_holder(text: str) -> str:
    try:
        rec = json.loads(text)
        return f"pid {rec['pid']} on {rec['host']} (since {rec['started']})"
    except (ValueError, KeyError, TypeError):
        return "another process (pid not yet recorded)"


# ---------------------------------------------------------------------------- no leftovers from a refused start
# Directories that existed before this process's entry point started (train.main records them before Hydra
# creates the run directory); None: not recorded, so nothing is ever removed.
_EXISTING_BEFORE: set[str] | None = None


def note_existing_dirs(paths: list[Path], depth: int = 3) -> None:
    """Remember which of `paths`, their ancestors and (up to `depth` levels) their subdirectories exist now."""
    global _EXISTING_BEFORE
    seen = set() if _EXISTING_BEFORE is None else _EXISTING_BEFORE
    for path in paths:
        path = Path(path).resolve()
        for p in (path, *path.parents):
            if p.is_dir():
                seen.add(str(p))
        level = [path] if path.is_dir() else []
        for _ in range(depth):
            level = [c for d in level for c in _subdirs(d)]
            seen.update(str(c) for c in level)
    _EXISTING_BEFORE = seen


def _subdirs(d: Path) -> list[Path]:
    try:
        return [c for c in d.iterdir() if c.is_dir() and not c.is_symlink()]
    except OSError:
        return []


def is_new_dir(path: Path) -> bool:
    """`path` did not exist when this process's entry point started (False when that was not recorded)."""
    return _EXISTING_BEFORE is not None and str(Path(path).resolve()) not in _EXISTING_BEFORE


def remove_new_empty_dirs(run_dir: Path) -> None:
    """After a refused start: remove `run_dir` and its ancestors while they are empty and did not exist before
    this process started (see `note_existing_dirs`)."""
    if _EXISTING_BEFORE is None:
        return
    path = Path(run_dir).resolve()
    for p in (path, *path.parents):
        if str(p) in _EXISTING_BEFORE or not p.is_dir() or any(p.iterdir()):
            break
        try:
            p.rmdir()
        except OSError:
            break


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2) + "\n").encode())


# config keys that may differ when an unfinished run is started again (they do not change what is trained;
# `teacher` may name the same checkpoint another way, and the runner refuses a resume whose teacher is another
# checkpoint than the one recorded in the run's); `history` is config.yaml's record of those changes
# (`resumed_config`); init_from (and its record, init_from_resolved) applies to a new run only: a resumed run loads
# its checkpoint
RESUME_MAY_DIFFER = ("force", "teacher", "device", "env.nthread", "train.torch_threads", "train.checkpoint_every",
                     "train.iterations", "train.max_diverged_frac", "train.precision", "eval.", "logger.", "history",
                     "init_from", "fork_from")


def _flat(d: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(d, dict):
        return {prefix.rstrip("."): d}
    out: dict[str, Any] = {}
    for k, v in d.items():
        out.update(_flat(v, f"{prefix}{k}."))
    return out


# config keys added after runs were already being made, with the value an older config.yaml (without them)
# trained with: an unfinished older run resumes if the new config keeps that value
ADDED_KEYS = {"env.backend": "batch", "env.warp.device": "cpu", "env.warp.nconmax": 64, "env.warp.njmax": 320,
              "algo.adaptive_from": 1, "algo.min_lr": 1e-5, "algo.critic_warmup_iterations": 0,
              "algo.init_action_mean": None, "algo.kickstart": None, "fork_from": None}
# the same for keys added to one task's config: defaulted only in an older config of that task (`task.name`);
# football's `first` is read only with a spawn curriculum, `on_foot` only with a reverse curriculum (both null in
# every earlier run)
ADDED_TASK_KEYS = {"football": {"task.ball.spawn.first": [0.27, -0.12], "task.ball.on_foot.hip_pitch": [-1.12, -1.02],
                                "task.ball.on_foot.knee": [0.25, 0.8], "task.ball.on_foot.hip_roll": [-0.1, 0.1],
                                "task.ball.on_foot.ball_offset": 0.0, "task.rewards.foot_ball_approach": None,
                                "task.rewards.foot_lift_near_ball": None, "task.rewards.joint_pose": None},
                   "suitcase": {"task.case.spawn.first": [0.48, -0.10],  # read only with a spawn curriculum
                                "task.rewards.joint_pose": None,  # the pose prior, off in every earlier run
                                "task.rewards.lift_load": None},  # the same
                   "skateboard": {"task.board.spawn.first": [0.6, 0.0], "task.rewards.joint_pose": None,
                                  # the reverse curriculum's (null in every earlier run)
                                  "task.board.on_deck.hip_pitch": [-0.8, -0.7], "task.board.on_deck.knee": [0.3, 0.5],
                                  "task.board.on_deck.hip_roll": [-0.05, 0.05],
                                  "task.board.on_deck.sole_from_centre": -0.12, "task.board.start_on_deck": None,
                                  # the two-foot start's (off in every earlier run)
                                  "task.board.on_deck.both_feet": 0.0, "task.board.on_deck.stride": 0.24,
                                  "task.board.on_deck.half_width": 0.04, "task.board.on_deck.crouch": 0.03}}


def with_added_keys(cfg: dict[str, Any]) -> dict[str, Any]:
    """A config.yaml as read, with every key of `ADDED_KEYS` and of `ADDED_TASK_KEYS` (for its task) that it
    lacks set to the value it trained with, where the key's section exists or, absent, came with it (its own
    parent section exists: `task.board.on_deck` is made for its keys): an older run still evaluates, plays,
    exports and teaches (a reward term added since needs its null entry to build the env)."""
    added = {**ADDED_KEYS, **ADDED_TASK_KEYS.get((cfg.get("task") or {}).get("name"), {})}
    for key, value in added.items():
        *parents, leaf = key.split(".")
        node: Any = cfg
        for i, p in enumerate(parents):
            if not isinstance(node, dict):
                break
            if i == len(parents) - 1 and p not in node:  # the key's own section, added with it
                node[p] = {}
            node = node.get(p)
        if isinstance(node, dict) and leaf not in node:
            node[leaf] = copy.deepcopy(value)
    return cfg


# where a run lives is not what it trains: the same directory spelled relative or absolute, with a trailing '/',
# named by run_dir= instead of runs_root=, or the whole runs directory moved, is the same run
LOCATION_KEYS = ("run_dir", "runs_root")


def config_differences(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Keys whose values differ between two resolved configs, ignoring `RESUME_MAY_DIFFER` and the run's location
    (`LOCATION_KEYS`); a key of `ADDED_KEYS` (or of `ADDED_TASK_KEYS` for old's task) missing from `old` counts
    as its value there."""
    a, b = _flat(old), _flat(new)
    for k, v in {**ADDED_KEYS, **ADDED_TASK_KEYS.get(a.get("task.name"), {})}.items():
        a.setdefault(k, v)
    keys = sorted(set(a) | set(b))
    ignored = (*RESUME_MAY_DIFFER, *LOCATION_KEYS)
    return [k for k in keys if a.get(k) != b.get(k) and not any(k == p or k.startswith(p) for p in ignored)]


# ---------------------------------------------------------------------------- when a run is finished
def evaluation_finished(ev: Mapping[str, Any], cfg: Mapping[str, Any] | None) -> bool | None:
    """Whether an eval.json evaluates a run whose training had reached its iterations: its own `run_finished`
    (written since that record existed), else its `iteration` against the config's `train.iterations`; None when
    neither can tell (an eval.json from before either was written, beside a config without the count)."""
    flag = ev.get("run_finished")
    if isinstance(flag, bool):
        return flag
    try:
        return int(ev["iteration"]) >= int(cfg["train"]["iterations"])  # type: ignore[index]
    except (KeyError, TypeError, ValueError):
        return None


def read_evaluation(run_dir: Path) -> dict[str, Any] | None:
    """The run directory's eval.json as a dict; None if it is absent, unreadable or not a mapping."""
    try:
        ev = json.loads((Path(run_dir) / "eval.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return ev if isinstance(ev, dict) else None


def run_finished(run_dir: Path, iterations: int | None = None) -> bool:
    """The one rule of a finished run, for train (skip it when started again), a Slurm requeue, a sweep relaunch
    and tables: its training reached `train.iterations` and its eval.json evaluates that final checkpoint (as
    the training's own final evaluation writes it). An eval.json of an unfinished run (`evaluate` between a
    preemption and the resume) does not finish it, nor does an unreadable one. An eval.json older than the
    `run_finished` record counts by its iteration, or, where nothing tells, as finished (as it always did).
    `iterations` (what a new start asks for): a run evaluated at fewer iterations is not finished for it, so
    `train.iterations=<more>` extends a finished run (the final evaluation then replaces its eval.json)."""
    ev = read_evaluation(run_dir)
    if ev is None:
        return False
    try:
        cfg = yaml.safe_load((Path(run_dir) / "config.yaml").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        cfg = None
    cfg = cfg if isinstance(cfg, dict) else None
    if evaluation_finished(ev, cfg) is False:
        return False
    if iterations is not None:
        done = ev.get("iteration", ((cfg or {}).get("train") or {}).get("iterations"))
        if isinstance(done, int) and done < int(iterations):
            return False
    return True


def unfinished_evaluation_note(ev: Mapping[str, Any]) -> str:
    """'evaluates iteration 9 of 30' for an eval.json of an unfinished run (what its iteration and count say)."""
    it, total = ev.get("iteration"), ev.get("iterations")
    return f"evaluates iteration {it}" + (f" of {total}" if total is not None else "")


def prepare_run_dir(run_dir: Path, force: bool, cfg: dict[str, Any] | None = None) -> str:
    """What to do with `run_dir`: "new" (start), "resume" (continue an unfinished run of the same config from
    its files) or "skip" (it finished: see `run_finished`).

    Nothing is deleted: with force=true an existing run is renamed to <dir>.old-<time> first. An unfinished
    run of a different config is an error (its differences are listed; where the run lives is not compared).
    An eval.json of an unfinished run stays until the final evaluation replaces it.
    """
    if not run_dir.exists() or not any(run_dir.iterdir()):
        return "new"
    if force:
        backup = run_dir.with_name(f"{run_dir.name}.old-{time.strftime('%Y%m%d-%H%M%S')}")
        run_dir.rename(backup)
        print(f"force=true: moved the existing run to {backup}")
        return "new"
    asked = int(cfg["train"]["iterations"]) if cfg is not None else None
    if run_finished(run_dir, asked):
        print(f"run {run_dir} already finished (its training reached train.iterations and eval.json evaluates "
              f"that checkpoint); skipping it (force=true retrains)")
        return "skip"
    ev = read_evaluation(run_dir)
    if ev is not None and run_finished(run_dir):  # finished at fewer iterations than asked for now
        print(f"run {run_dir} finished at iteration {ev.get('iteration', '?')}; train.iterations={asked} extends "
              f"it (the final evaluation replaces its eval.json)")
    elif ev is not None:
        print(f"run {run_dir} is not finished: its eval.json {unfinished_evaluation_note(ev)}; training "
              f"continues (the final evaluation replaces that eval.json)")
    if holds_run(run_dir):
        cfg_path = run_dir / "config.yaml"
        if cfg is None or not cfg_path.is_file():
            raise BlindDexError(
                f"run directory {run_dir} holds an unfinished run without its config.yaml; pass force=true to move "
                f"it aside and start over, or choose another seed / runs_root")
        diff = config_differences(read_run_config(run_dir), cfg)
        if diff:
            raise BlindDexError(
                f"run directory {run_dir} holds an unfinished run of another config (differs in {', '.join(diff[:6])}"
                f"{' ...' if len(diff) > 6 else ''}); pass force=true to move it aside, or choose another runs_root")
        return "resume"
    return "new"



def resumed_config(old: Mapping[str, Any], new: Mapping[str, Any], iteration: int,
                   forked: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The config.yaml of a resumed run: the new values, and under `history` every earlier change plus this
    one -- `{iteration: <the checkpoint it resumed from>, changed: {key: [old, new]}}` -- when keys changed. A
    fork (`forked`: `fork_source`'s record) always adds its entry, with `forked_from` and the source's commit."""
    a, b = _flat({k: v for k, v in old.items() if k != "history"}), _flat(dict(new))
    changed = {k: [a.get(k), b.get(k)] for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)
               and not (k in LOCATION_KEYS and _same_place(a.get(k), b.get(k)))}
    history = list(old.get("history") or [])
    if forked is not None:
        history.append({"iteration": int(iteration), "forked_from": forked["run"], "commit": forked["commit"],
                        "changed": changed})
    elif changed:
        history.append({"iteration": int(iteration), "changed": changed})
    out = dict(new)
    if history:
        out["history"] = history
    return out


def holds_run(run_dir: Path) -> bool:
    """Whether `run_dir` holds a run's progress (a checkpoint or metrics): what a start resumes rather than begins."""
    return (Path(run_dir) / "checkpoint.pt").exists() or (Path(run_dir) / "metrics.jsonl").exists()


def fork_source(cfg: Mapping[str, Any], run_dir: Path) -> dict[str, Any] | None:
    """`fork_from`'s source, checked before anything is written: {run, commit, config}; None when fork_from is
    unset or `run_dir` already holds this fork (it resumes as any run does: a fork happens once)."""
    from blinddex.checkpoint import Checkpoint
    from blinddex.errors import CheckpointError, ConfigError

    given = cfg.get("fork_from")
    if not given:
        return None
    run_dir = Path(run_dir)
    if holds_run(run_dir) and not cfg.get("force"):
        if not (run_dir / "config.yaml").is_file():
            return None  # prepare_run_dir says what that directory is
        recorded = read_run_config(run_dir).get("fork_from")
        if not (recorded and _same_place(recorded, given)):
            raise ConfigError(f"fork_from={given}: {run_dir} already holds a run"
                              f"{f' (a fork of {recorded})' if recorded else ''}; a fork starts a new run_dir "
                              f"(or leave fork_from out to go on with that run)")
        return None
    where = f"fork_from={given}"
    source = Path(str(given)).expanduser()
    if _same_place(source, run_dir):
        raise ConfigError(f"{where}: that is this run's own directory; a fork starts a new run_dir")
    if cfg.get("init_from"):
        raise ConfigError(f"{where}: a fork starts from that run's checkpoint; init_from={cfg['init_from']} "
                          f"(a warm start of a new run) cannot be given with it")
    if not (source / "checkpoint.pt").is_file() or not (source / "config.yaml").is_file():
        raise ConfigError(f"{where}: not a run directory with a checkpoint (it needs checkpoint.pt and config.yaml)")
    old = read_run_config(source)
    for key, mine, theirs in (("task", cfg["task"]["name"], old["task"]["name"]),
                              ("variant", cfg["variant"]["name"], old["variant"]["name"]),
                              ("seed", cfg["seed"], old["seed"])):
        if mine != theirs:
            raise ConfigError(f"{where}: that run is {key}={theirs}, this one {key}={mine}; a fork keeps its "
                              f"source's task, variant and seed (it goes on with its random states; init_from "
                              f"warm-starts a new run across tasks and variants)")
    try:  # checked again on the copy the fork loads (`Runner.resume`): a source still training moves on
        iteration = Checkpoint.load(source / "checkpoint.pt").iteration
    except CheckpointError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    check_fork_iteration(given, iteration, int(cfg["train"]["iterations"]))
    commit = (source / "git.txt").read_text(encoding="utf-8").strip() if (source / "git.txt").is_file() else None
    return {"run": str(source.resolve()), "commit": commit, "config": old}


def check_fork_iteration(given: Any, iteration: int, wanted: int) -> None:
    """A fork trains only past its source's checkpoint (checked on the source, then on the copy loaded)."""
    from blinddex.errors import ConfigError

    if iteration >= wanted:
        raise ConfigError(f"fork_from={given}: its checkpoint is at iteration {iteration}; train.iterations="
                          f"{wanted} must be larger for the fork to train")


def fork_files(forked: Mapping[str, Any], run_dir: Path, cfg: Mapping[str, Any], iteration: int,
               checkpoint_copy: Path) -> int:
    """Make the locked `run_dir` the fork, once its source's checkpoint (`checkpoint_copy`, a temporary copy in
    `run_dir`) has loaded: config.yaml (this run's, with the history entry), git.txt (this code's commit), the
    checkpoint, then the source's metrics.jsonl cut back to `iteration`. Returns the rows kept. A kill between two
    of them leaves a run that starts the fork again (no checkpoint yet) or resumes it (the checkpoint there)."""
    source = Path(forked["run"])
    new = dict(cfg)
    if forked["config"].get("init_from_resolved") is not None:  # what the source was warm-started from stays
        new["init_from_resolved"] = forked["config"]["init_from_resolved"]
    write_config(run_dir, resumed_config(forked["config"], new, iteration, forked=forked))
    atomic_write_bytes(run_dir / "git.txt", (git_commit() + "\n").encode())
    with writing(run_dir / "checkpoint.pt"):
        os.replace(checkpoint_copy, run_dir / "checkpoint.pt")
    if not (source / "metrics.jsonl").is_file():
        return 0
    tmp = run_dir / f".metrics.jsonl.tmp{os.getpid()}"  # a kill leaves it to the next start's clean-up
    with writing(run_dir / "metrics.jsonl"):
        shutil.copyfile(source / "metrics.jsonl", tmp)
        os.replace(tmp, run_dir / "metrics.jsonl")
    return truncate_metrics(run_dir / "metrics.jsonl", iteration)


def _same_place(a: Any, b: Any) -> bool:
    """Two spellings of one directory (relative or absolute, a trailing '/'), as seen from here."""
    try:
        return Path(str(a)).resolve() == Path(str(b)).resolve()
    except (OSError, RuntimeError, ValueError):
        return False


def mujoco_log(path: Path):
    """A context manager: MuJoCo's warnings and errors go to `path` (not to MUJOCO_LOG.TXT in the working
    directory, nor to the console) until it exits, when the previous settings come back."""
    import contextlib

    import mujoco

    @contextlib.contextmanager
    def _ctx():
        cfg = mujoco.MjLogConfig.get()
        before = (cfg.logfile, cfg.logto_console, cfg.logto_file)
        cfg.logfile, cfg.logto_console, cfg.logto_file = str(path), False, True
        cfg.set()
        try:
            yield
        finally:
            cfg = mujoco.MjLogConfig.get()
            cfg.logfile, cfg.logto_console, cfg.logto_file = before
            cfg.set()

    return _ctx()


def write_run_files(run_dir: Path, cfg: Mapping[str, Any]) -> None:
    """The resolved config and the git commit of the code that trains this run."""
    with writing(run_dir):
        run_dir.mkdir(parents=True, exist_ok=True)
    write_config(run_dir, cfg)
    atomic_write_bytes(run_dir / "git.txt", (git_commit() + "\n").encode())


def write_config(run_dir: Path, cfg: Mapping[str, Any]) -> None:
    atomic_write_bytes(run_dir / "config.yaml",
                       yaml.safe_dump(dict(cfg), sort_keys=False, allow_unicode=True).encode("utf-8"))


class MetricsLog:
    """Appends one JSON line per iteration to metrics.jsonl (flushed each line). A full disk is a `WriteError`;
    a line it cut is dropped by the next resume (`truncate_metrics`)."""

    def __init__(self, path: Path):
        self.path = path
        with writing(path):
            self._f = open(path, "a", encoding="utf-8")

    def write(self, row: Mapping[str, Any]) -> None:
        with writing(self.path):
            self._f.write(json.dumps(row) + "\n")
            self._f.flush()

    def close(self) -> None:
        try:
            self._f.close()
        except OSError:  # the buffer could not be flushed (full disk): the error was reported at the write
            pass


def truncate_metrics(path: Path, last_iteration: int) -> int:
    """Keep the rows of metrics.jsonl up to `last_iteration` (a resumed run re-logs the rest); a line cut by a
    kill is dropped. Rewritten atomically; returns the number of rows kept."""
    if not path.exists():
        return 0
    kept = []
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            row = json.loads(line)
            iteration = int(row.get("iteration", 0))
        except (ValueError, AttributeError, TypeError):  # a cut line, or not a row
            continue
        if iteration <= last_iteration:
            kept.append(line)
    atomic_write_bytes(path, "".join(line + "\n" for line in kept).encode())
    return len(kept)


def read_metrics(path: Path) -> list[dict[str, Any]]:
    """All rows of a metrics.jsonl."""
    with open(path, encoding="utf-8") as f:
        return [json.loads(line) for line in f if line.strip()]


def format_duration(seconds: float) -> str:
    seconds = max(0, int(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}h{m:02d}m" if h else f"{m}m{s:02d}s"


class RunLog:
    """`<run>/train.log` for as long as a run is open: every logging record (warnings, preemption, the
    learner's notes) and everything the run says on the console (`say`: progress lines, resume, evaluation),
    so that the file holds what the job printed about this run — on a cluster too, where stdout goes to the
    scheduler's log folder. Appends: a resumed or requeued run continues the same file."""

    FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"

    def __init__(self, path: Path):
        self.path = Path(path)
        self.handler: logging.Handler | None = None
        self.echo = logging.getLogger("blinddex.run")  # console lines, written to the file only
        self.echo.propagate = False
        self.echo.setLevel(logging.INFO)

    def __enter__(self) -> "RunLog":
        with writing(self.path):
            self.handler = _QuietFileHandler(self.path, encoding="utf-8")
        self.handler.setFormatter(logging.Formatter(self.FORMAT))
        logging.getLogger().addHandler(self.handler)
        self.echo.addHandler(self.handler)
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self.handler is not None and exc is not None and not isinstance(exc, KeyboardInterrupt):
            name = type(exc).__name__
            if name != "Preempted":  # a preemption is logged where it happens
                logging.getLogger("blinddex.train").error("the run stopped: %s", exc if str(exc) else name)
        if self.handler is not None:
            logging.getLogger().removeHandler(self.handler)
            self.echo.removeHandler(self.handler)
            self.handler.close()
            self.handler = None

    def say(self, text: str, stream=None) -> None:
        """Print `text` (stdout) and, while the log is open, append it to train.log."""
        print(text, file=stream or sys.stdout, flush=True)
        if self.handler is not None:
            self.echo.info(text)


class _QuietFileHandler(logging.FileHandler):
    """train.log's handler: a record it cannot write (a full disk) is dropped without logging's own traceback;
    the write that matters (checkpoint, metrics, eval.json) reports the disk in one line."""

    def handleError(self, record: logging.LogRecord) -> None:
        exc = sys.exc_info()[1]
        if isinstance(exc, OSError) and exc.errno in STORAGE_ERRNOS:
            return  # the disk: dropped quietly
        super().handleError(record)  # a broken record (format string, argument) is still reported


class Progress:
    """One console line per iteration: iteration, frames/s, key metrics, elapsed and ETA.

    The ETA is the remaining iterations times the mean duration of the last `window` iterations (of all of them
    before that many have run), so that it follows the current pace: a paused process, a machine shared for a
    while, or slow first iterations do not bias it for the rest of the run."""

    def __init__(self, total: int, stream=sys.stdout, first: int = 1, echo: "RunLog | None" = None,
                 window: int = 50):
        self.total, self.first = total, first  # `first` > 1 when a run resumes
        self.start = time.monotonic()
        self.stream = stream
        self.echo = echo  # also written to the run's train.log
        self._ends = collections.deque([self.start], maxlen=window + 1)  # end times of the last iterations

    def line(self, it: int, fps: float, fields: Mapping[str, Any]) -> str:
        now = time.monotonic()
        elapsed = now - self.start
        self._ends.append(now)
        eta = (now - self._ends[0]) / (len(self._ends) - 1) * (self.total - it)
        parts = [f"it {it:>{len(str(self.total))}}/{self.total}", f"{fps:,.0f} fps"]
        for key, value in fields.items():
            if value is None:
                continue
            parts.append(f"{key} {value:.4g}" if isinstance(value, float) else f"{key} {value}")
        parts.append(f"elapsed {format_duration(elapsed)}")
        parts.append(f"ETA {format_duration(eta)}")
        text = " | ".join(parts)
        if self.echo is not None:
            self.echo.say(text, self.stream)
        else:
            print(text, file=self.stream, flush=True)
        return text


class WandbLogger:
    """Weights & Biases logging of the metrics rows (offline by default); never stops training."""

    def __init__(self, cfg: dict[str, Any], run_dir: Path):
        self.run = None
        lcfg = cfg["logger"]
        if lcfg["name"] != "wandb":
            return
        try:
            import wandb

            # no HOME (a bare job): wandb's cache in this run, for this call only (a multirun's next job, or a
            # render subprocess, must not inherit it)
            no_home = not os.environ.get("HOME") and not os.environ.get("XDG_CACHE_HOME")
            if no_home:
                os.environ["XDG_CACHE_HOME"] = str(run_dir / "wandb" / ".cache")
            try:
                self.run = wandb.init(
                    project=lcfg["project"], entity=lcfg.get("entity"), mode=lcfg["mode"], dir=str(run_dir),
                    name=f"{cfg['task']['name']}-{cfg['variant']['name']}-s{cfg['seed']}", config=cfg,
                    settings=wandb.Settings(console="off", silent=True),
                )
            finally:
                if no_home:
                    os.environ.pop("XDG_CACHE_HOME", None)
        except Exception as exc:  # a logger must never stop training
            log.warning("wandb could not start (%s); continuing with metrics.jsonl only", exc)

    def log(self, row: dict[str, Any], step: int) -> None:
        if self.run is not None:
            self.run.log(row, step=step)

    def video(self, path: Path, step: int, fps: int) -> None:
        """Log an MP4 as `rollout` (never stops training)."""
        if self.run is None:
            return
        try:
            import wandb

            self.run.log({"rollout": wandb.Video(str(path), fps=fps, format="mp4")}, step=step)
        except Exception as exc:  # noqa: BLE001
            log.warning("wandb could not log the video %s (%s)", path, exc)

    def finish(self) -> None:
        if self.run is not None:
            self.run.finish()
