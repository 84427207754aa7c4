"""scripts/suitcase_bar_contact.py: where a suitcase policy's plate is while it touches the bar."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import load_script

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "suitcase_bar_contact.py"


def test_it_reads_a_suitcase_run_and_refuses_another_task_in_one_line(smoke_runs, capsys):
    mod = load_script(SCRIPT)
    run = smoke_runs("suitcase", "privileged")
    mod.main([f"run={run}", "episodes=4"])
    out = capsys.readouterr().out
    assert f"{run}: " in out and "control steps with the plate on the bar in 4 episodes" in out
    for argv, what in (([f"run={smoke_runs('locomotion', 'imu_pe')}"], "a locomotion run"),
                       ([f"run={run}", "episodes=0"], "episodes")):
        with pytest.raises(SystemExit) as exc:
            mod.main(argv)
        err = capsys.readouterr().err.strip().splitlines()
        assert exc.value.code == 2 and len(err) == 1 and err[0].startswith("error: ") and what in err[0]
