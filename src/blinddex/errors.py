"""User-facing errors: entry points print their message as one line on stderr and exit with status 2.

Output piped into a reader that stops early (`python -m blinddex.plot RUN --table | head`) ends the program
quietly, with status 1 and no traceback, as a shell tool does.
"""

from __future__ import annotations

import functools
import os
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
    a closed stdout (BrokenPipeError) exits quietly with status 1."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except BlindDexError as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)
        except BrokenPipeError:
            # the reader of stdout has gone: point stdout at /dev/null so that the interpreter's final flush
            # cannot raise a second time, and stop
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            sys.exit(1)

    return wrapper  # type: ignore[return-value]
