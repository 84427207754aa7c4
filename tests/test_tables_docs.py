"""The results table printed from data: documented-only rows, run directories that replace them, keeping a run,
the README's table equal to `python -m blinddex.tables docs/results`, and the tables CLI's one argument style."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from blinddex import tables

REPO = Path(__file__).resolve().parents[1]
BEGIN = "<!-- results: python -m blinddex.tables docs/results -->"
END = "<!-- end results -->"

DOC_ROWS = [
    {"task": "locomotion", "variant": "imu_pe", "seed": 0,
     "metrics": {"survival_pct": 97.9, "lin_vel_err": 0.208, "estimator_err": 0.035},
     "frames": 10450944, "hours": 1.32, "date": "2026-12-15", "commit": "622b355",
     "cpu": "Intel Xeon with AMX (amx_bf16), 2 cores", "page": "docs/walking.md"},
    {"task": "locomotion", "variant": "noimu_pe", "seed": 0,
     "metrics": {"survival_pct": 93.2, "lin_vel_err": 0.262, "estimator_err": 0.062},
     "frames": 10450944, "hours": 1.30, "date": "2026-12-15", "commit": "05b81ba",
     "cpu": "Intel Xeon with AMX (amx_bf16), 2 cores", "page": "docs/walking.md"},
]


def _tree(tmp_path: Path, rows=DOC_ROWS) -> Path:
    root = tmp_path / "results"
    root.mkdir()
    (root / "documented.yaml").write_text(yaml.safe_dump({"rows": rows}, sort_keys=False))
    return root


def _run(root: Path, task: str, variant: str, seed: int, metrics: dict, iteration: int = 400,
         training: dict | None = None) -> Path:
    run = root / task / variant / f"seed{seed}"
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump({"seed": seed, "task": {"name": task},
                                                     "variant": {"name": variant}, "env": {"num_envs": 256},
                                                     "algo": {"steps_per_env": 24}}))
    (run / "git.txt").write_text("abcdef0123456789abcdef0123456789abcdef01\n")
    (run / "eval.json").write_text(json.dumps({"task": task, "variant": variant, "seed": seed, "episodes": 512,
                                               "iteration": iteration, "metrics": metrics}))
    if training is not None:
        (run / "training.json").write_text(json.dumps(training))
    return run


def _row(text: str, label: str) -> list[str]:
    line = next(line for line in text.splitlines() if line.startswith(f"| {label} |"))
    return [c.strip() for c in line.split("|")[1:-1]]


def _header(text: str) -> list[str]:
    line = next(line for line in text.splitlines() if line.startswith("| Policy"))
    return [c.strip() for c in line.split("|")[1:-1]]


def test_documented_rows_are_printed_and_marked(tmp_path):
    root = _tree(tmp_path)
    text = tables.build(root, "locomotion", "md", seeds=[0])
    assert _header(text)[-3:] == ["frames (M)", "hours", "data"]
    cells = _row(text, "+IMU+PE")
    # the values as documented, with the decimals they were written with (0.208, not 0.2080), beside the paper's
    assert cells[:8] == ["+IMU+PE", "1", "97.9 ± n/a", "96.1 ± 0.5", "0.208 ± n/a", "0.3370 ± 0.0040",
                         "0.035 ± n/a", "0.2121 ± 0.0211"]
    assert cells[8:] == ["10.45", "1.32", "documented only"]
    assert _row(text, "-IMU+PE")[-3:] == ["10.45", "1.30", "documented only"]
    assert _row(text, "-IMU-PE")[2] == "-" and _row(text, "-IMU-PE")[-1] == "-"  # no data: nothing invented
    # each documented row is placed by date, commit, CPU and page
    assert ("- +IMU+PE seed 0: documented only, 2026-12-15, commit 622b355, Intel Xeon with AMX (amx_bf16), "
            "2 cores (docs/walking.md)") in text
    assert "no runs yet: -IMU-PE (noimu_nope)" in text
    # a task with documented rows only is listed without --task too
    assert tables.build(root).startswith("### locomotion")


def test_a_run_directory_replaces_the_documented_row(tmp_path):
    root = _tree(tmp_path)
    run = _run(root, "locomotion", "imu_pe", 0, {"survival_pct": 88.25, "lin_vel_err": 0.3, "estimator_err": 0.05},
               training={"iterations": 400, "frames": 2457600, "hours": 0.26, "date": "2026-12-18",
                         "cpu": "Intel Xeon with AMX (amx_bf16), 2 cores"})
    text = tables.build(root, "locomotion", "md", seeds=[0])
    cells = _row(text, "+IMU+PE")
    assert cells[2] == "88.2 ± n/a" and cells[4] == "0.3000 ± n/a"  # the run's own value at the table's digits
    assert cells[-3:] == ["2.46", "0.26", "runs"]
    assert "97.9" not in text.split("\n- ")[0].split("| +IMU+PE |")[1].split("\n")[0]
    assert f"- +IMU+PE seed 0: run {run}, commit abcdef0, 2026-12-18, Intel Xeon with AMX (amx_bf16), 2 cores" in text
    assert "+IMU+PE seed 0: documented only" not in text
    assert _row(text, "-IMU+PE")[-1] == "documented only"  # the other documented row stays
    # a second seed from a run next to a documented seed: mean over both, marked as mixed
    _run(root, "locomotion", "noimu_pe", 1, {"survival_pct": 91.2, "lin_vel_err": 0.3, "estimator_err": 0.06},
         iteration=1701)
    mixed = _row(tables.build(root, "locomotion", "md", seeds=[0, 1]), "-IMU+PE")
    assert mixed[1] == "2" and mixed[2] == "92.2 ± 1.4" and mixed[-3:] == ["10.45", "1.30", "runs + documented"]


def test_keep_copies_the_small_files_and_the_table_reads_them(tmp_path):
    run = tmp_path / "runs" / "football" / "privileged" / "seed0"
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump({"seed": 0, "run_dir": str(run), "runs_root": str(run.parents[2]),
                                                     "env": {"num_envs": 256}, "algo": {"steps_per_env": 24},
                                                     "init_from_resolved": {"path": str(tmp_path / "priors" /
                                                                                        "g1_walking.pt")}}))
    (run / "git.txt").write_text("a6639256407d26b8dc21bb6b66998f3f03fc0645\n")
    (run / "checkpoint.pt").write_bytes(b"\0" * 1000)
    rows = [{"iteration": i, "frames": 6144 * i, "collect_s": 1.5, "update_s": 4.5} for i in range(1, 601)]
    (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (run / "eval.json").write_text(json.dumps({"task": "football", "variant": "privileged", "seed": 0,
                                               "episodes": 1024, "iteration": 600,
                                               "metrics": {"success_pct": 0.0, "loc_err_cm": 0.11}}))
    root = tmp_path / "results"
    tables.main([str(root), f"keep={run}", "cpu=Intel Xeon Skylake 2.0 GHz, 2 cores, no bf16 units"])
    kept = root / "football" / "privileged" / "seed0"
    assert sorted(p.name for p in kept.iterdir()) == ["config.yaml", "eval.json", "git.txt", "training.json"]
    assert str(tmp_path) not in (kept / "config.yaml").read_text()  # no machine path is kept
    assert yaml.safe_load((kept / "config.yaml").read_text())["init_from_resolved"]["path"] == "priors/g1_walking.pt"
    training = json.loads((kept / "training.json").read_text())
    assert training["frames"] == 3686400 and training["hours"] == 1.0 and training["iterations"] == 600
    text = tables.build(root, "football", "md", seeds=[0])
    assert _row(text, "Privileged")[-3:] == ["3.69", "1.00", "runs"]
    assert "commit a663925, " in text and "Intel Xeon Skylake 2.0 GHz, 2 cores, no bf16 units" in text


@pytest.mark.parametrize("rows, fragment", [
    ([{**DOC_ROWS[0], "commit": None, "seeds": 3}], "unknown seeds"),
    ([{k: v for k, v in DOC_ROWS[0].items() if k != "cpu"}], "missing cpu"),
    ([{**DOC_ROWS[0], "variant": "blind_se"}], "no paper table row"),
    ([DOC_ROWS[0], DOC_ROWS[0]], "a second row"),
    ([{**DOC_ROWS[0], "metrics": {"survival_pct": "high"}}], "metrics must map"),
    ([{**DOC_ROWS[0], "frames": 1.5}], "frames must be an integer"),
])
def test_a_malformed_documented_file_is_one_error_naming_the_row(tmp_path, rows, fragment):
    root = _tree(tmp_path, rows)
    with pytest.raises(tables.ConfigError, match=fragment) as info:
        tables.build(root)
    assert "documented.yaml row" in str(info.value) and "\n" not in str(info.value)


def test_the_readme_table_is_what_tables_prints_from_docs_results(monkeypatch, capsys):
    readme = (REPO / "README.md").read_text()
    assert readme.count(BEGIN) == 1 and readme.count(END) == 1, "README.md needs the results block markers"
    shown = readme.split(BEGIN)[1].split(END)[0].strip("\n")
    monkeypatch.chdir(REPO)
    tables.main(["docs/results"])  # as the README says: python -m blinddex.tables docs/results, from the repo root
    printed = capsys.readouterr().out.strip("\n")
    assert shown == printed, ("README.md's results table differs from `python -m blinddex.tables docs/results`: "
                              "paste that command's output between the README's results markers")
    assert "documented only" in printed
    for task in ("locomotion", "football", "skateboard", "suitcase"):
        assert f"### {task} (" in printed


def test_the_tables_cli_takes_key_value_lists_its_keys_and_refuses_in_one_line(tmp_path, capsys):
    root = _tree(tmp_path)
    tables.main([str(root), "task=locomotion", "format=csv", "seeds=0"])
    out = capsys.readouterr().out
    assert out.splitlines()[1].startswith("locomotion,+IMU+PE,1,97.9 ± n/a,96.1 ± 0.5,0.208 ± n/a")
    with pytest.raises(SystemExit) as info:
        tables.main(["--help"])
    assert info.value.code == 0
    help_text = capsys.readouterr().out
    for key in ("root", "task=", "format=", "seeds=", "keep=", "cpu="):
        assert key in help_text
    for argv, fragment in [([str(root), "colour=red"], "unknown key 'colour'"),
                           ([str(root), "format=xml"], "invalid choice"),
                           ([str(root), "seeds=4-1"], "malformed range"),
                           ([str(tmp_path / "nope")], "is not a directory"),
                           ([str(root), f"keep={tmp_path}"], "no eval.json")]:
        with pytest.raises(SystemExit) as info:
            tables.main(argv)
        err = capsys.readouterr().err
        assert info.value.code == 2 and err.startswith("error: ") and fragment in err and err.count("\n") == 1, err
    assert sorted(p.name for p in root.iterdir()) == ["documented.yaml"]  # a refused keep wrote nothing


def test_tables_imports_neither_torch_torchrl_nor_mujoco():
    code = ("import sys, blinddex.tables; "
            "print(','.join(m for m in ('torch', 'torchrl', 'mujoco', 'hydra') if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "", proc.stdout + proc.stderr
