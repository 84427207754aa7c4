"""One argument style for the non-Hydra entry points (blinddex.cli): key=value or --key value, --help lists each
key with its default, a bad key or value is one line naming the valid keys with exit status 2, and every entry
point is a console script. In-process (each command's `main(argv)`), nothing trained."""

from __future__ import annotations

import importlib
import importlib.metadata
import json
import subprocess
import sys
from pathlib import Path

import pytest

from blinddex import cli
from blinddex.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]

# each command's keys, in --help's order (the documented interface: a renamed or lost key fails here)
KEYS = {
    "plot": ["run", "out", "table", "every", "probe", "upto", "window"],
    "sweep": ["sweep", "seeds", "variants", "dry_run", "wait"],
    "figures": ["root", "out", "task"],
    "play": ["run", "onnx", "episodes", "seed", "export", "video"],
    "bench": ["envs", "threads", "reps", "window", "rss_envs", "update_frames", "precision", "device", "quick_envs",
              "paper_envs", "iterations", "quick", "out", "silent", "backend", "warp_device"],
}
# a value each command refuses, and what its line names
BAD_VALUE = {
    "plot": (["run=x", "every=0"], "--every"),
    "sweep": (["sweeps/football.yaml", "dry_run=maybe"], "dry_run=maybe"),
    "figures": (["root=nowhere"], "runs root nowhere is not a directory"),
    "play": (["run=x", "episodes=-1"], "--episodes"),
    "bench": (["backend=mjx"], "invalid choice: 'mjx'"),
}
SCRIPTS = ("train", "evaluate", "tables", "plot", "sweep", "figures", "export", "play", "bench", "render")


def _main(command: str, argv: list[str], capsys) -> tuple[int, str, str]:
    """Run `blinddex.<command>.main(argv)`: (exit status, stdout, stderr)."""
    main = importlib.import_module(f"blinddex.{command}").main
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out, err = capsys.readouterr()
    return exc.value.code, out, err


def _one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("command", sorted(KEYS))
@pytest.mark.parametrize("bad", ["bogus=1", "--bogus"])
def test_an_unknown_key_is_one_line_naming_the_valid_keys(command, bad, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing may be written: the directory stays empty
    if command == "sweep":  # its other key=value words are train overrides: a bare word is its unknown key
        bad = bad.replace("=1", "")
        argv = [str(REPO / "sweeps" / "football.yaml"), bad, "--dry-run"]
    else:
        argv = [bad]
    code, out, err = _main(command, argv, capsys)
    line = _one_error_line(err)
    assert code == 2 and "bogus" in line and out == ""
    assert "keys: " + ", ".join(KEYS[command]) in line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", sorted(BAD_VALUE))
def test_a_bad_value_is_one_line_with_exit_2(command, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(REPO if command == "sweep" else tmp_path)
    argv, says = BAD_VALUE[command]
    code, _, err = _main(command, argv, capsys)
    assert code == 2 and says in _one_error_line(err), err


@pytest.mark.parametrize("command", sorted(KEYS))
def test_help_lists_every_key_with_its_default(command, capsys):
    code, out, err = _main(command, ["--help"], capsys)
    assert code == 0 and err == ""
    assert out.startswith(f"usage: python -m blinddex.{command} ")
    heads = [out.find(h) for h in ("\npositional arguments:\n", "\noptions:\n") if h in out]
    listing = out[min(heads):].split("\n\n" + "Targets")[0]  # bench's epilog follows the keys
    # each key's line: `key=VALUE, --key VALUE` (an option) or `key` (a positional argument)
    listed = [line.split()[0].rstrip(",").split("=")[0] for line in listing.splitlines()
              if line.startswith("  ") and not line.startswith("   ")]
    assert [k for k in listed if k not in ("-h", "KEY")] == KEYS[command], out
    options = [k for k in KEYS[command] if f"  {k}=" in out]
    assert " ".join(out.split()).count("(default: ") >= len(options) > 0


def test_help_shows_the_defaults_themselves(capsys):
    _, out, _ = _main("plot", ["--help"], capsys)
    flat = " ".join(out.split())
    assert "every=EVERY, --every EVERY table: one row every N iterations (default: 100)" in flat
    assert "table=true|false, --table, --no-table" in flat and "(default: false)" in flat
    _, out, _ = _main("play", ["--help"], capsys)
    assert "onnx=true|false" in out and "(default: true)" in " ".join(out.split())
    assert "(default: 1000)" in out


def test_key_value_and_flags_read_the_same(tmp_path):
    keys = (cli.Key("run", type=Path, nargs="+", positional=True, help="runs"),
            cli.Key("every", 100, "rows", type=cli.positive(int)),
            cli.Key("table", False, "a table", switch=True),
            cli.Key("onnx", True, "onnx", switch=True),
            cli.Key("warp_device", "cpu", "device"))
    a = cli.parse(["run=a", "every=3", "table=true", "onnx=false", "warp_device=cuda", "run=b"], "p", None, *keys)
    b = cli.parse(["a", "--every", "3", "--table", "--no-onnx", "--warp-device=cuda", "b"], "p", None, *keys)
    c = cli.parse(["--every=3", "a", "b", "table=yes", "onnx=0", "warp-device=cuda"], "p", None, *keys)
    assert vars(a) == vars(b) == vars(c) == {"run": [Path("a"), Path("b")], "every": 3, "table": True,
                                             "onnx": False, "warp_device": "cuda"}
    assert vars(cli.parse(["a"], "p", None, *keys)) == {"run": [Path("a")], "every": 100, "table": False,
                                                        "onnx": True, "warp_device": "cpu"}
    swept = tmp_path / "seed=1"  # a Hydra sweep directory: a path, not a key
    swept.mkdir()
    assert cli.parse([str(swept)], "p", None, *keys).run == [swept]
    with pytest.raises(ConfigError, match=r"unknown key 'seed' \(in 'seed=1'\); keys: run, every, table, onnx, "
                                          r"warp_device \(--help describes them\)"):
        cli.parse(["a", "seed=1"], "p", None, *keys)
    with pytest.raises(ConfigError, match="table=maybe: expected table=true or table=false"):
        cli.parse(["a", "table=maybe"], "p", None, *keys)
    with pytest.raises(ConfigError, match="the following arguments are required: run"):
        cli.parse([], "p", None, *keys)


def test_a_passthrough_list_keeps_other_overrides():
    keys = (cli.Key("sweep", type=Path, positional=True, required=True),
            cli.Key("seeds", None, "seeds"), cli.Key("dry_run", False, "dry", switch=True),
            cli.Key("overrides", positional=True, nargs="*"))
    args = cli.parse(["s.yaml", "scale=smoke", "dry_run=true", "hydra/launcher=slurm", "seeds=0-1", "train.lr=1"],
                     "p", None, *keys, passthrough="overrides")
    assert vars(args) == {"sweep": Path("s.yaml"), "seeds": "0-1", "dry_run": True,
                          "overrides": ["scale=smoke", "hydra/launcher=slurm", "train.lr=1"]}


def test_plot_table_reads_key_value_as_flags(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    rows = [{"iteration": i, "frames": 1000 * i, "episodes": 1, "episode/length": 10 * i, "episode/survived": 1.0}
            for i in range(1, 5)]
    (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    from blinddex import plot

    plot.main([f"run={run}", "table=true", "every=2", "window=2"])
    by_key = capsys.readouterr().out
    plot.main([str(run), "--table", "--every", "2", "--window", "2"])
    assert capsys.readouterr().out == by_key and "| 2 | 0.00 | 0 | 15 | 100.0 |" in by_key
    assert not (run / "learning_curve.png").exists()


def test_sweep_takes_its_keys_as_key_value(capsys, monkeypatch):
    monkeypatch.chdir(REPO)
    from blinddex import sweep

    sweep.main(["sweeps/football.yaml", "dry_run=true", "seeds=0", "variants=privileged", "scale=smoke"])
    by_key = capsys.readouterr().out
    sweep.main(["sweeps/football.yaml", "--dry-run", "--seeds", "0", "scale=smoke", "--variants=privileged"])
    assert capsys.readouterr().out == by_key
    assert "1 jobs in 1 stage(s)" in by_key and "variant=privileged seed=0 scale=paper scale=smoke" in by_key


def test_every_entry_point_is_a_console_script():
    eps = {ep.name: ep for ep in importlib.metadata.distribution("blinddex").entry_points
           if ep.group == "console_scripts"}
    assert set(eps) == {f"blinddex-{name}" for name in SCRIPTS}
    for name in SCRIPTS:
        ep = eps[f"blinddex-{name}"]
        assert ep.value == f"blinddex.{name}:main"
        assert callable(ep.load())


def test_the_cli_module_imports_nothing_heavy():
    code = ("import sys, blinddex.cli; heavy = [m for m in ('torch', 'torchrl', 'mujoco', 'hydra') if m in "
            "sys.modules]; print(','.join(heavy) or 'none')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "none"
