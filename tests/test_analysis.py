"""The analysis stage on a synthetic runs root with known numbers: tables, figures, the notebook."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from blinddex import figures, tables

REPO = Path(__file__).resolve().parents[1]


def _run(root: Path, task: str, variant: str, seed: int, metrics: dict | None, curve=None, steps=None):
    run = root / task / variant / f"seed{seed}"
    if run.exists():  # a second run of the same seed: build it beside, the caller moves it
        run = run.with_name(f"seed{seed}.new")
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump({"task": {"name": task}, "variant": {"name": variant},
                                                     "seed": seed}))
    rows = curve or [{"iteration": 1, "mean_reward": 0.0}]
    (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    if metrics is not None:
        (run / "eval.json").write_text(json.dumps({"task": task, "variant": variant, "seed": seed, "episodes": 64,
                                                   "metrics": metrics}))
    if steps is not None:
        np.savez_compressed(run / "eval_steps.npz", **steps)
    return run


def _steps(rng, drop_to: float):
    """Two episodes: the error falls from ~20 cm to `drop_to` at first contact (t = 0.5 s)."""
    t = np.tile(np.arange(0, 2.0, 0.02), 2)
    since = t - 0.5
    err = np.where(since < 0, 20.0, drop_to) + rng.normal(0, 0.5, t.shape)
    return {"episode": np.repeat([0, 1], len(t) // 2).astype(np.int32), "t": t.astype(np.float16),
            "since_contact": since.astype(np.float16), "err_ball_pos_cm": err.astype(np.float16)}


@pytest.fixture
def root(tmp_path):
    rng = np.random.default_rng(0)
    r = tmp_path / "runs"
    for seed, (succ, loc) in enumerate([(90.0, 12.0), (95.0, 10.0), (100.0, 11.0)]):
        curve = [{"iteration": i, "episode/success": succ / 100 * i / 3, "episode/length": 100.0 * i,
                  "episode/contact_time": 0.1 * i, "estimator/rmse_ball_pos_cm": loc + 3 - i} for i in (1, 2, 3)]
        _run(r, "football", "blind_nose", seed, {"success_pct": succ, "loc_err_cm": loc}, curve,
             _steps(rng, drop_to=loc / 5))
    _run(r, "football", "privileged", 0, {"success_pct": 99.0, "loc_err_cm": 1.0})
    _run(r, "football", "privileged", 3, {"success_pct": 97.0, "loc_err_cm": None})  # a metric without data
    _run(r, "football", "blind_se", 1, None)  # unfinished: no eval.json
    bad = _run(r, "football", "distilled", 0, None)
    (bad / "eval.json").write_text("{not json")
    _run(r, "locomotion", "imu_pe", 0, {"survival_pct": 50.0, "lin_vel_err": 0.5, "estimator_err": 0.25})
    old = _run(r, "locomotion", "imu_pe", 0, {"survival_pct": 0.0, "lin_vel_err": 9.0, "estimator_err": 9.0})
    old.rename(old.with_name("seed0.old-20261214-010203"))  # moved aside by force=true: not counted
    _run(r, "locomotion", "imu_pe", 1, {"survival_pct": 60.0, "lin_vel_err": 0.7, "estimator_err": 0.35})
    return r


def test_aggregation_mean_std_and_best_seed(root):
    found = tables.scan(root)
    agg = tables.aggregate(found.runs, "football", tables.paper_tables()["football"]).set_index("variant")
    row = agg.loc["blind_nose"]
    assert row["seeds"] == [0, 1, 2]
    assert row["success_pct_mean"] == pytest.approx(95.0) and row["success_pct_std"] == pytest.approx(5.0)  # ddof=1
    assert row["loc_err_cm_mean"] == pytest.approx(11.0) and row["loc_err_cm_std"] == pytest.approx(1.0)
    assert row["best_seed"] == 2 and row["loc_err_cm_best"] == 11.0  # best by success; its own loc error
    priv = agg.loc["privileged"]
    assert priv["seeds"] == [0, 3] and priv["success_pct_mean"] == pytest.approx(98.0)
    assert priv["loc_err_cm_mean"] == 1.0  # the null metric is skipped, not averaged as 0
    assert math.isnan(agg.loc["blind_se"]["success_pct_mean"]) and agg.loc["blind_se"]["seeds"] == []


def test_tables_print_rounded_values_paper_values_and_what_is_missing(root):
    text = tables.build(root, "football", "md", seeds=[0, 1, 2])
    lines = text.splitlines()
    header = next(line for line in lines if line.startswith("| Policy"))
    order = [line.split("|")[1].strip() for line in lines if line.startswith("| ") and line is not header]
    assert order == ["Privileged", "Distilled", "Blind-SE", "Blind+SE"]  # the paper's row order
    blind = next(line for line in lines if line.startswith("| Blind-SE"))
    cells = [c.strip() for c in blind.split("|")[1:-1]]
    assert cells[:6] == ["Blind-SE", "3", "95.0 ± 5.0", "100.0", "92.9 ± 1.2", "94.3"]
    assert cells[6:] == ["11.00 ± 1.00", "11.00", "9.51 ± 1.11", "8.97"]
    assert "Privileged (privileged): missing seeds [1, 2]" in text
    assert "unfinished run (no eval.json):" in text and "blind_se" in text
    assert "skipped" in text and "distilled/seed0/eval.json" in text
    assert "sample standard deviation" in text
    # the title counts our seeds (privileged 2, blind_nose 3); the paper's own count stays in its caption
    assert lines[0].startswith("### football (ours: 2-3 seeds per row, mean ± std; paper: ")
    walking = tables.build(root, "locomotion", "md", seeds=[0, 1]).splitlines()[0]
    assert walking.startswith("### locomotion (ours: 2 seeds, mean ± std; paper: ") and "(5 seeds" in walking
    csv = tables.build(root, "locomotion", "csv", seeds=[0, 1])
    assert csv.splitlines()[1].startswith("locomotion,+IMU+PE,2,55.0 ± 7.1,96.1 ± 0.5,0.6000 ± 0.1414")
    latex = tables.build(root, "football", "latex")
    assert "\\begin{tabular}" in latex and "95.0 $\\pm$ 5.0" in latex and "Success (\\%)" in latex


def test_tables_cli_and_bad_input(root, tmp_path):
    from conftest import assert_clean_error, call, run

    proc = run("blinddex.tables", str(root), "--task", "football", cwd=tmp_path)  # a fresh interpreter once
    assert proc.returncode == 0 and "Blind-SE" in proc.stdout, proc.stderr
    assert_clean_error(call("blinddex.tables", str(tmp_path / "nope"), cwd=tmp_path), "not a directory")
    assert_clean_error(call("blinddex.tables", str(root), "--task", "juggling", cwd=tmp_path), "juggling", "football")
    assert_clean_error(call("blinddex.tables", str(root), "--seeds", "4-1", cwd=tmp_path), "malformed range")


def test_figures_write_png(root, tmp_path):
    written = figures.build(root, tmp_path / "figs")
    names = sorted(p.name for p in written)
    assert names == ["football_contact_timing.png", "football_learning.png", "locomotion_learning.png"]
    for p in written:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def test_figures_leave_out_an_evaluation_of_an_unfinished_run_as_tables_does(tmp_path):
    """The contact-timing figure reads eval_steps.npz only of evaluations tables counts: not one written by an
    `evaluate` between a preemption and the resume (its eval.json says run_finished false, or its iteration is
    below train.iterations); a config.yaml with non-ASCII text is read as UTF-8 whatever the locale."""
    from blinddex.figures import _evaluation_counts, _runs

    cases = {"finished": {"run_finished": True}, "unfinished": {"run_finished": False},
             "old_short": {"iteration": 9}, "old_full": {"iteration": 30}, "no_eval": None}
    for name, ev in cases.items():
        run = tmp_path / "football" / name / "seed0"
        run.mkdir(parents=True)
        (run / "config.yaml").write_bytes(yaml.safe_dump(
            {"task": {"name": "football"}, "variant": {"name": name}, "seed": 0, "train": {"iterations": 30},
             "runs_root": "runs/ünï"}, allow_unicode=True).encode("utf-8"))
        if ev is not None:
            (run / "eval.json").write_text(json.dumps(ev))
    counts = {v: _evaluation_counts(run) for _, v, _, run in _runs(tmp_path)}
    assert counts == {"finished": True, "unfinished": False, "old_short": False, "old_full": True, "no_eval": True}


def test_notebook_runs_on_the_synthetic_root(root, capsys):
    nb = json.loads((REPO / "analysis" / "tables.ipynb").read_text())
    code = ["".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code"]
    assert code[0].startswith("ROOT = ")
    scope: dict = {}
    exec(f"ROOT = {str(root)!r}", scope)
    for source in code[1:]:
        exec(compile(source, "tables.ipynb", "exec"), scope)
    out = capsys.readouterr().out
    assert "Blind-SE" in out and "95.0 ± 5.0" in out
    assert (root / "figures" / "football_contact_timing.png").is_file()


def _milestone_rows():
    # iterations 1-4; 0, 2, 1, 3 finished episodes; 1 minute (30 s + 30 s) each
    return [{"iteration": i + 1, "frames": 1000 * (i + 1), "episodes": n, "collect_s": 30.0, "update_s": 30.0,
             **({"episode/survived": s, "episode/length": ln, "episode/lin_vel_err": e} if n else {})}
            for i, (n, s, ln, e) in enumerate([(0, None, None, None), (2, 0.0, 100.0, 0.8), (1, 1.0, 1000.0, 0.5),
                                               (3, 1.0, 1000.0, 0.2)])]


def test_rolling_survival_and_first_reaching_by_hand():
    from blinddex.plot import first_reaching, minutes_spent, rolling_mean

    rows = _milestone_rows()
    # window 2, weighted by finished episodes: -, 0/2, (0*2 + 1*1)/3, (1*1 + 1*3)/4
    assert rolling_mean(rows, "episode/survived", window=2) == [None, 0.0, pytest.approx(1 / 3), 1.0]
    # window 4: the whole history, (0*2 + 1*1 + 1*3)/6 at the end
    assert rolling_mean(rows, "episode/survived", window=4)[-1] == pytest.approx(4 / 6)
    assert minutes_spent(rows) == [1.0, 2.0, 3.0, 4.0]
    assert first_reaching(rows, threshold=0.3, window=2) == {"iteration": 3, "frames": 3000, "minutes": 3.0}
    assert first_reaching(rows, threshold=0.5, window=2)["iteration"] == 4
    missed = first_reaching(rows, threshold=0.9, window=4)  # rolling 0, 1/3, 4/6 at most
    assert missed["iteration"] is None and missed["best"] == pytest.approx(4 / 6) and missed["best_iteration"] == 4


def test_plot_table_cli_prints_the_curve_and_milestones(tmp_path):
    from conftest import call

    run = tmp_path / "runs" / "locomotion" / "imu_pe" / "seed0"
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump({"task": {"name": "locomotion"}}))
    (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in _milestone_rows()))
    proc = call("blinddex.plot", str(run), "--table", "--every", "2", "--window", "2", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout.splitlines()
    assert out[0] == "| iteration | frames (M) | minutes | episode length | survived (%) | lin_vel_err |"
    # iteration 2: window 2 = iterations 1-2 (episodes only in 2); iteration 4 = iterations 3-4: (1000*1 + 1000*3)/4
    assert out[2] == "| 2 | 0.00 | 2 | 100 | 0.0 | 0.800 |"
    assert out[3] == "| 4 | 0.00 | 4 | 1000 | 100.0 | 0.275 |"  # (0.5*1 + 0.2*3)/4
    assert "first reaches 50% survival: iteration 4, 0.00 M frames, 4 min" in proc.stdout
    assert "first reaches 90% survival: iteration 4" in proc.stdout
    assert not (run / "learning_curve.png").exists()  # --table prints instead of plotting


def test_run_labels_name_what_differs():
    from blinddex.plot import run_labels

    base = {"seed": 0, "runs_root": "a", "train": {"iterations": 3000, "video_every": 500},
            "algo": {"adaptive_from": 800, "lr": 3e-4}, "variant": {"name": "imu_pe", "label": "+IMU+PE"}}
    ab = {**base, "runs_root": "b", "train": {"iterations": 1701, "video_every": 0},
          "algo": {"adaptive_from": 400, "lr": 3e-4}, "env": {"backend": "mujoco"}}  # env: a key only one has
    assert run_labels([base, ab], ["r1", "r2"]) == ["algo.adaptive_from=800", "algo.adaptive_from=400"]
    other = {**base, "variant": {"name": "noimu_nope", "label": "-IMU-PE"}, "seed": 1}
    assert run_labels([base, other], ["r1", "r2"]) == ["seed=0, variant.name=imu_pe", "seed=1, variant.name=noimu_nope"]
    assert run_labels([base, {**base, "runs_root": "c"}], ["r1", "r2"]) == ["r1", "r2"]  # only bookkeeping differs
    assert run_labels([base, None], ["r1", "r2"]) == ["r1", "r2"]
    resumed = {**base, "history": [{"iteration": 250, "changed": {"train.iterations": [250, 500]}}]}
    forked = {**ab, "history": [{"iteration": 300, "changed": {"algo.adaptive_from": [800, 400]}}]}
    assert run_labels([resumed, forked], ["r1", "r2"]) == ["algo.adaptive_from=800", "algo.adaptive_from=400"]
    assert run_labels([base, ab, dict(ab)], ["r1", "r2", "r3"]) == [
        "r1: algo.adaptive_from=800", "r2: algo.adaptive_from=400", "r3: algo.adaptive_from=400"]


def test_plot_compares_several_runs(tmp_path):
    """Two runs on the CLI: one figure (nothing written into the runs), and --table prints each run's table
    under its label, with its own milestones."""
    from conftest import call

    runs = []
    for name, delay in (("a", 0), ("b", 1)):
        run = tmp_path / name
        run.mkdir()
        (run / "config.yaml").write_text(yaml.safe_dump({"task": {"name": "locomotion"},
                                                         "algo": {"adaptive_from": 400 * (delay + 1)}}))
        rows = _milestone_rows()
        if delay:  # the same curve one iteration later
            rows = [{**rows[0], "iteration": 1}] + [{**r, "iteration": r["iteration"] + 1,
                                                     "frames": r["frames"] + 1000} for r in rows]
        (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
        runs.append(str(run))
    proc = call("blinddex.plot", *runs, "--out", str(tmp_path / "ab.png"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "ab.png").stat().st_size > 10_000
    assert not any((tmp_path / n / "learning_curve.png").exists() for n in "ab")
    proc = call("blinddex.plot", *runs, "--table", "--every", "2", "--window", "2", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    a, b = proc.stdout.split("## algo.adaptive_from=400")[1].split("## algo.adaptive_from=800")
    assert "first reaches 50% survival: iteration 4," in a and "first reaches 50% survival: iteration 5," in b
    for bad, says in (((runs[0], str(tmp_path / "nope")), "no metrics.jsonl in"),
                      ((runs[0], runs[0] + "/"), "given more than once"),
                      ((*runs, "--out", str(tmp_path / "ab.txt")), "must be a file ending in .png")):
        proc = call("blinddex.plot", *bad, cwd=tmp_path)
        assert proc.returncode == 2 and says in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr


def test_probe_table_puts_runs_side_by_side_over_their_last_iterations(tmp_path):
    """`plot A B probe=true window=2`: one row per run, episode-weighted means over its last 2 iterations up to
    the last iteration both reached, and why episodes ended (a termination that never fired has no column)."""
    from conftest import call

    def rows(success, fell):
        # iterations 1-3 with 1, 2, 2 finished episodes
        return [{"iteration": i + 1, "frames": 6144 * (i + 1), "episodes": n, "collect_s": 60.0, "update_s": 60.0,
                 "episode/length": ln, "episode/success": sc, "episode/contact_time": 0.5 * sc,
                 "episode/ended_by/fall": f, "episode/ended_by/ball_force": 0.0}
                for i, (n, ln, sc, f) in enumerate(zip((1, 2, 2), (100.0, 200.0, 300.0), success, fell))]

    runs = []
    for name, lr, success, fell in (("a", 3e-4, (0.0, 0.5, 1.0), (1.0, 0.5, 0.0)), ("b", 1e-4, (0.0, 0.0, 0.5),
                                                                                     (1.0, 1.0, 0.5))):
        run = tmp_path / name
        run.mkdir()
        (run / "config.yaml").write_text(yaml.safe_dump({"task": {"name": "football"}, "algo": {"lr": lr}}))
        body = rows(success, fell)[: 3 if name == "a" else 2]  # b stopped after iteration 2
        (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in body))
        runs.append(str(run))
    proc = call("blinddex.plot", *runs, "probe=true", "window=2", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout.splitlines()
    # football's foot_ball_dist is not in these metrics: no column for it
    assert out[0] == "| run | iterations | frames (M) | minutes | length | success (%) | contact_time | fall (%) |"
    # up to iteration 2 (b's last): a = (1*100 + 2*200)/3 = 166.7, success (0*1 + 0.5*2)/3 = 33.3 %, fall 66.7 %
    assert out[2] == "| algo.lr=0.0003 | 1–2 | 0.01 | 4 | 167 | 33.3 | 0.167 | 66.7 |"
    assert out[3] == "| algo.lr=0.0001 | 1–2 | 0.01 | 4 | 167 | 0.0 | 0.000 | 100.0 |"
    proc = call("blinddex.plot", runs[0], "probe=true", "window=2", cwd=tmp_path)  # a alone: iterations 2-3
    assert proc.stdout.splitlines()[2] == "| " + runs[0] + " | 2–3 | 0.02 | 6 | 250 | 75.0 | 0.375 | 25.0 |"


def test_compare_loads_a_cut_run_and_every_tasks_metrics(tmp_path, capsys):
    """A writer killed mid-line leaves a cut last line: the run still loads, without it (a cut line elsewhere is
    an error naming it); a comparison's panels are the union of its runs' tasks' metrics."""
    from blinddex.errors import BlindDexError
    from blinddex.plot import _load_run, compare_keys

    run = tmp_path / "cut"
    run.mkdir()
    good = "".join(json.dumps(r) + "\n" for r in _milestone_rows())
    (run / "metrics.jsonl").write_text(good + '{"iteration": 5, "fra')
    rows, cfg = _load_run(run)
    assert [r["iteration"] for r in rows] == [1, 2, 3, 4] and cfg is None
    assert "skipping its cut last line 5" in capsys.readouterr().err
    (run / "metrics.jsonl").write_text('{"iteration": 1, "fra\n' + good)
    with pytest.raises(BlindDexError, match="line 1 of .*metrics.jsonl is not JSON"):
        _load_run(run)
    loco = [k for k, *_ in compare_keys({"task": {"name": "locomotion"}})]
    ball = [k for k, *_ in compare_keys({"task": {"name": "football"}})]
    assert loco[:2] == ball[:2] == ["episode/length", "episode/survived"] and "episode/lin_vel_err" in loco
    assert "episode/success" in ball and "episode/success" not in loco
    assert [k for k, *_ in compare_keys({"task": None})] == ["episode/length", "episode/survived"]


def test_a_figure_names_a_run_without_the_machines_path(tmp_path, monkeypatch):
    """The learning curve's title: a run inside the working directory by its relative path, one outside it by its
    last three parts only (a published PNG must not carry a home or /tmp path)."""
    from blinddex.plot import run_name

    run = tmp_path / "elsewhere" / "football" / "privileged" / "seed0"
    run.mkdir(parents=True)
    monkeypatch.chdir(tmp_path / "elsewhere")
    assert run_name(run) == "football/privileged/seed0"
    assert run_name(Path("football/privileged/seed0")) == "football/privileged/seed0"
    monkeypatch.chdir(REPO)
    assert run_name(run) == "…/football/privileged/seed0"
    assert str(tmp_path) not in run_name(run)
