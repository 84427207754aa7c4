"""Refactors change no number: a 20-iteration smoke training reproduces, bit for bit, the metrics recorded
before them. Walking's rows were recorded at commit a663925, before envs/core.py and config.py were split into
modules (the split reproduced them). Football's were recorded again on 2026-12-18 when its critic gained the
termination references (support foot start, ball spawn point; the critic's input and so its initialization
changed), with the split already in place; re-recorded on 2026-12-18 (16b6432 and after) when two optional reward
terms, switched off, added their (zero) `episode/reward/*` keys: every recorded value was unchanged.

The recorded rows (tests/data/golden_<task>_<variant>.jsonl, timing fields left out) were written by

    python -m blinddex.train task=<task> variant=<variant> scale=smoke seed=0 logger=none train.iterations=20 \
        train.precision=fp32 env.nthread=1 train.torch_threads=1 eval.enabled=false

on an Intel Xeon with AMX (2 cores), torch 2.13.0 (CPU), mujoco 4.0. Floating-point results may differ on another
CPU (other SIMD kernels in torch and MuJoCo): where the CPU differs from the recorded one the comparison is skipped
(say so), and a deliberate change of the numbers re-records the files with the command above.
"""

from __future__ import annotations

import json
import platform
from pathlib import Path

import pytest

from conftest import compose_train

DATA = Path(__file__).parent / "data"
TIMING = {"fps", "collect_s", "update_s"}  # wall-clock measurements, never reproducible
RECORDED_CPU = "Intel(R) Xeon(R) Processor|amx_bf16"


def _cpu() -> str:
    """The CPU's model name and whether it has AMX (the kernels torch picks depend on both)."""
    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor()
    model = next((line.split(":", 1)[1].strip() for line in info.splitlines() if line.startswith("model name")), "?")
    return f"{model}|{'amx_bf16' if 'amx_bf16' in info else 'no-amx'}"


@pytest.mark.parametrize("task,variant", [("locomotion", "imu_pe"), ("football", "blind_se")])
def test_smoke_training_reproduces_the_recorded_metrics_bit_for_bit(tmp_path, task, variant):
    if _cpu() != RECORDED_CPU:
        pytest.skip(f"golden metrics were recorded on {RECORDED_CPU!r}, this CPU is {_cpu()!r}")
    from blinddex.runner import Runner

    cfg = compose_train(f"task={task}", f"variant={variant}", "seed=0", "train.iterations=20",
                        "train.precision=fp32", "env.nthread=1", "train.torch_threads=1", "eval.enabled=false",
                        f"run_dir={tmp_path / 'run'}")
    Runner(cfg).run()
    got = [{k: v for k, v in json.loads(line).items() if k not in TIMING}
           for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    want = [json.loads(line) for line in (DATA / f"golden_{task}_{variant}.jsonl").read_text().splitlines()]
    assert len(got) == len(want) == 20
    for row, (g, w) in enumerate(zip(got, want), start=1):
        assert g.keys() == w.keys(), f"iteration {row}: keys differ: {sorted(g.keys() ^ w.keys())}"
        diff = {k: (g[k], w[k]) for k in w if g[k] != w[k]}
        assert not diff, f"iteration {row}: {diff}"
