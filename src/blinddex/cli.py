"""The one argument style of the non-Hydra entry points (tables, plot, sweep, figures, export, play, bench, render).

Every key is given as `key=value` (the Hydra entry points' style) or as `--key value` / `--key=value`; a switch
as `key=true` / `key=false`, `--key` / `--no-key`; a positional key (`plot`'s runs, `tables`' root) bare or as
`key=value`. `--help` lists every key with its default and help. An unknown key, a bad value or a missing one is
one line, `error: <command>: <what is wrong>; keys: <the valid keys>`, with exit status 2
(a `ConfigError`, printed by the entry point's `exit_on_user_error` guard).

    args = cli.parse(argv, "python -m blinddex.plot", __doc__,
                     cli.Key("run", type=Path, nargs="+", positional=True, help="run directory"),
                     cli.Key("every", 100, "one row every N iterations", type=cli.positive(int)),
                     cli.Key("table", False, "print a table instead of plotting", switch=True))

This module imports neither torch, torchrl, mujoco nor Hydra: the analysis commands start fast.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from blinddex.errors import ConfigError

TRUE, FALSE = ("true", "yes", "1", "on"), ("false", "no", "0", "off")
NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")  # a negative value (`seconds=-1`), not a flag


@dataclass(frozen=True)
class Key:
    """One key of an entry point: its name, default and help, how its value is read (`type`, `choices`), and
    whether it is a switch (true / false), a positional argument (`nargs` as argparse's) or required."""

    name: str
    default: Any = None
    help: str = ""
    type: Callable[[str], Any] | None = None
    choices: Sequence[Any] | None = None
    switch: bool = False
    positional: bool = False
    nargs: str | int | None = None
    required: bool = False
    metavar: str | None = None


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """`--help` of the blinddex CLIs: each key as `key=VALUE, --key VALUE` with its help and its default (unless
    the help says it: `(default: every task)`); the description (the module's docstring, usage examples included)
    as it is written."""

    def _format_action_invocation(self, action: argparse.Action) -> str:
        if not action.option_strings or isinstance(action, argparse._HelpAction):
            return super()._format_action_invocation(action)
        flag = next((s for s in action.option_strings if s.startswith("--")), action.option_strings[0])
        if action.nargs == 0:
            negated = f", --no-{flag[2:]}" if isinstance(action, argparse.BooleanOptionalAction) else ""
            return f"{action.dest}=true|false, {flag}{negated}"
        metavar = self._metavar_formatter(action, action.dest.upper())(1)[0]
        return f"{action.dest}={metavar}, {flag} {metavar}"

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if isinstance(action, argparse._HelpAction) or "%(default)" in text or "(default" in text:
            return text
        if getattr(action, "passthrough", False):
            return text
        if not action.option_strings:  # a positional key
            return f"{text} (also {action.dest}=...)" if text else f"(also {action.dest}=...)"
        default = action.default
        if isinstance(default, bool):
            shown = str(default).lower()
        elif default is None or default == argparse.SUPPRESS:
            shown = "none" if not action.required else "required"
        else:
            shown = str(default).replace("%", "%%")
        return f"{text} (default: {shown})" if text else f"(default: {shown})"


class ArgumentParser(argparse.ArgumentParser):
    """argparse for the blinddex CLIs: a usage error is one line (`error: <prog>: <message>; keys: ...`), exit
    status 2; `parse` reads `key=value` as well as `--key value`."""

    def __init__(self, *args, passthrough: str | None = None, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        kwargs.setdefault("allow_abbrev", False)  # `--tab` is not `--table`: a key is named in full
        super().__init__(*args, **kwargs)
        self.passthrough = passthrough  # the positional list that keeps unknown key=value words (sweep's overrides)

    def error(self, message: str):  # type: ignore[override]
        keys = self.keys()
        listed = f"; keys: {', '.join(keys)}" if keys else ""
        raise ConfigError(f"{self.prog}: {message}{listed} (--help describes them)")

    def keys(self) -> list[str]:
        """The names of this command's keys, in the order they were added (not --help, not the passthrough)."""
        return [a.dest for a in self._actions
                if not isinstance(a, argparse._HelpAction) and a.dest != self.passthrough]

    def _by_key(self) -> dict[str, argparse.Action]:
        return {a.dest: a for a in self._actions
                if not isinstance(a, argparse._HelpAction) and a.dest != self.passthrough}

    def to_flags(self, argv: Sequence[str]) -> list[str]:
        """argv with every `key=value` of a known key written as argparse reads it: `--key=value`, `--key` /
        `--no-key` for a switch, the bare value for a positional key. An unknown `key=value` is an error naming
        the keys, unless the parser has a passthrough list (it is kept there) or the word names an existing
        path (a Hydra sweep directory `seed=1`); so is an unknown `--flag`."""
        by_key, out, rest = self._by_key(), [], False
        for arg in argv:
            key, sep, value = arg.partition("=")
            name = key.replace("-", "_")
            is_flag = not rest and arg.startswith("-") and arg not in ("-", "--") and not NUMBER.match(arg)
            if is_flag and key not in self._option_string_actions:
                self.error(f"unknown key {key!r}")
            if rest or not sep or arg.startswith("-") or not name.isidentifier():
                rest = rest or arg == "--"
                out.append(arg)
                continue
            action = by_key.get(name)
            if action is None:
                if self.passthrough is None and not Path(arg).exists():
                    self.error(f"unknown key {key!r} (in {arg!r})")
                out.append(arg)
            elif not action.option_strings:
                out.append(value)
            elif action.nargs == 0:  # a switch
                flag = next(s for s in action.option_strings if s.startswith("--"))  # --key of --key / --no-key
                if value.lower() in TRUE:
                    out.append(flag)
                elif value.lower() in FALSE:
                    if isinstance(action, argparse.BooleanOptionalAction):
                        out.append("--no-" + flag[2:])
                    elif action.default:
                        self.error(f"{arg}: {key} cannot be switched off")
                else:
                    self.error(f"{arg}: expected {key}=true or {key}=false")
            else:
                out.append(f"{action.option_strings[-1]}={value}")
        return out

    def parse(self, argv: Sequence[str] | None = None) -> argparse.Namespace:
        """Parse argv (sys.argv[1:] when None) in any order of keys, flags and positional arguments."""
        words = self.to_flags(sys.argv[1:] if argv is None else list(argv))
        return self.parse_intermixed_args(words)

    def format_usage(self) -> str:
        self._key_usage()
        return super().format_usage()

    def format_help(self) -> str:
        self._key_usage()
        return super().format_help()

    def _key_usage(self) -> None:
        """The usage line in the key=value style, unless the command gave its own."""
        if self.usage is not None:
            return
        parts = []
        for a in self._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            if not a.option_strings:
                name = a.metavar or a.dest.upper()
                parts.append({"+": f"{name} [{name} ...]", "*": f"[{name} ...]", "?": f"[{name}]"}.get(a.nargs, name))
            else:
                parts.append(f"[{a.dest}=true|false]" if a.nargs == 0 else f"[{a.dest}={a.metavar or a.dest.upper()}]")
        self.usage = " ".join(["%(prog)s", *parts, "[--help]"])


def parser_of(prog: str, doc: str | None, *keys: Key, passthrough: str | None = None,
              epilog: str | None = None) -> ArgumentParser:
    """The parser of an entry point with these keys; `doc` (the module's docstring) is its --help description."""
    parser = ArgumentParser(prog=prog, description=(doc or "").strip() or None, epilog=epilog,
                            passthrough=passthrough)
    for k in keys:
        extra: dict[str, Any] = {"help": k.help}
        if k.metavar:
            extra["metavar"] = k.metavar
        if k.positional:
            nargs = k.nargs if k.nargs is not None else (None if k.required or k.default is None else "?")
            action = parser.add_argument(k.name, type=k.type, choices=k.choices, nargs=nargs, default=k.default,
                                         **extra)
            action.passthrough = k.name == passthrough  # type: ignore[attr-defined]
        elif k.switch:
            parser.add_argument("--" + k.name.replace("_", "-"), dest=k.name, action=argparse.BooleanOptionalAction,
                                default=bool(k.default), **extra)
        else:
            parser.add_argument("--" + k.name.replace("_", "-"), dest=k.name, type=k.type, choices=k.choices,
                                nargs=k.nargs, default=k.default, required=k.required, **extra)
    return parser


def parse(argv: Sequence[str] | None, prog: str, doc: str | None, *keys: Key, passthrough: str | None = None,
          epilog: str | None = None) -> argparse.Namespace:
    """Build an entry point's parser from its keys and parse argv (sys.argv[1:] when None) in one call."""
    return parser_of(prog, doc, *keys, passthrough=passthrough, epilog=epilog).parse(argv)


def positive(kind=int):
    """An argparse type: a number > 0 (a count, a duration, a size); anything else is one error naming it."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a {kind.__name__}") from None
        if not value > 0:
            raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
        return value

    parse.__name__ = f"positive {kind.__name__}"
    return parse


def non_negative_int(text: str) -> int:
    """An argparse type: an integer >= 0 (a seed)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0")
    return value


_INT_RANGE = re.compile(r"^(\d+)-(\d+)$")


def parse_int_list(text: str, what: str = "value") -> list[int]:
    """`0-4`, `1,4-6,9` or `3` -> the integers, in order (ranges inclusive); anything else is an error naming it."""
    out: list[int] = []
    for item in str(text).split(","):
        item = item.strip()
        m = _INT_RANGE.match(item)
        if m:
            lo, hi = int(m.group(1)), int(m.group(2))
            if hi < lo:
                raise ConfigError(f"malformed range {item!r} in {what} {text!r}: A-B needs A <= B")
            out.extend(range(lo, hi + 1))
        elif item.isdigit():
            out.append(int(item))
        else:
            raise ConfigError(f"malformed {what} {text!r}: expected integers >= 0 and ranges A-B (e.g. 0-4 or 1,3,5-7)")
    return out


def check_output(path: str | Path, key: str, *, is_dir: bool = False, make_parents: bool = True,
                 suffixes: Sequence[str] = ()) -> Path:
    """`path` (the value of `key`) can be written before any work starts: an existing file where a file goes (or
    nothing), never a directory for a file nor a file for a directory, its suffix one of `suffixes` when given,
    and a writable directory to hold it (with `make_parents`, the nearest existing ancestor, as the writer
    creates the rest). One error naming the key and the reason otherwise; returns the path."""
    import os

    p = Path(path).expanduser()
    if is_dir and p.exists() and not p.is_dir():
        raise ConfigError(f"{key}={path}: is a file; {key} is the directory the files go to")
    if not is_dir and p.is_dir():
        raise ConfigError(f"{key}={path}: is a directory; {key} is the file to write")
    if suffixes and not is_dir and p.suffix.lower() not in suffixes:
        raise ConfigError(f"{key}={path}: must be a file ending in {' / '.join(suffixes)}")
    holder = p if is_dir and p.is_dir() else p.absolute().parent
    if make_parents:
        while not holder.exists() and holder.parent != holder:
            holder = holder.parent
    if not holder.is_dir():
        what = "does not exist" if not holder.exists() else "is a file"
        raise ConfigError(f"{key}={path}: cannot be written, {holder} {what}")
    if not os.access(holder, os.W_OK | os.X_OK):
        raise ConfigError(f"{key}={path}: cannot be written, {holder} is read-only for this user")
    return p


# characters the analysis commands print (tables, curves) and what a stream that cannot encode them shows
_ASCII_FALLBACK = {"±": "+-", "–": "-", "—": "-", "×": "x", "≥": ">=", "≤": "<=", "…": "...", "·": ".", "°": " deg",
                   "µ": "u", "→": "->", "✓": "v", "✗": "x"}


def printable(text: str, stream: Any = None) -> str:
    """`text` as `stream` (stdout by default) can encode it: unchanged where it can (UTF-8), else with each
    known symbol spelled in ASCII (± as +-, – as -) and any other one as '?' (PYTHONIOENCODING=ascii, LC_ALL=C
    without UTF-8 mode)."""
    import codecs

    encoding = getattr(stream if stream is not None else sys.stdout, "encoding", None) or "utf-8"
    try:
        codecs.lookup(encoding)
    except LookupError:
        encoding = "ascii"
    try:
        text.encode(encoding)
        return text
    except UnicodeEncodeError:
        for symbol, ascii_text in _ASCII_FALLBACK.items():
            text = text.replace(symbol, ascii_text)
        return text.encode(encoding, errors="replace").decode(encoding, errors="replace")


def echo(text: str = "", file: Any = None) -> None:
    """print(text) that a stream with a narrow encoding does not crash on (`printable`)."""
    stream = file if file is not None else sys.stdout
    print(printable(text, stream), file=stream)
