"""User-facing errors: entry points print their message as one line on stderr and exit with status 2.

Output piped into a reader that stops early (`python -m blinddex.plot RUN --table | head`) ends the program
quietly, with status 1 and no traceback, as a shell tool does (the entry points' own output; what Hydra prints for
`--help` or `--cfg` is Hydra's).
"""

from __future__ import annotations

import functools
import os
import select
import sys
from typing import Callable, TypeVar

F = TypeVar("F", bound=Callable)


class BlindDexError(Exception):
    """A problem with the user's input (config, asset, checkpoint), reported without a traceback."""


class ConfigError(BlindDexError):
    """An invalid configuration: unknown task or variant, unsupported pair, bad value."""


class CheckpointError(BlindDexError):
    """A missing, corrupt or incompatible checkpoint."""


def exit_on_user_error(fn: F) -> F:
    """The one guard of every entry point: a BlindDexError becomes `error: <message>` on stderr, exit status 2;
    a closed stdout (the reader of a pipe stopped early) ends the program quietly with status 1. Another broken
    pipe (a child process, a socket) is raised as it is."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            out = fn(*args, **kwargs)
            sys.stdout.flush()  # inside the guard: what is still buffered can meet a closed pipe too
            return out
        except BlindDexError as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)
        except BrokenPipeError:
            if not _stdout_is_closed():
                raise
            try:  # the interpreter's last flush at exit must not meet the closed pipe a second time
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            except (OSError, ValueError, AttributeError):
                pass
            sys.exit(1)

    return wrapper  # type: ignore[return-value]


def _stdout_is_closed() -> bool:
    """Whether the reader of stdout has gone: a flush meets the broken pipe, or the pipe reports an error."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        return True
    except (OSError, ValueError):
        return False
    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poller.poll(0))
    except (OSError, ValueError, AttributeError):
        return False
