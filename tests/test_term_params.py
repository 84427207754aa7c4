"""A term's parameters are checked when the config is validated and when the env is built: a misspelled or a
missing parameter of a reward, termination or event is one line naming the parameters the term takes, exit 2,
before anything is written."""

from __future__ import annotations

import sys

import pytest

from blinddex.envs import mdp
from blinddex.envs.registry import all_tasks
from blinddex.envs.terms import check_task_terms, describe_params, term_params, term_table
from blinddex.errors import ConfigError
from conftest import compose_train


def test_parameters_are_read_from_the_term_signature():
    def rew(s, std, power=2.0):
        return s

    def event(env, ids, max_vel_xy, scale=1.0):
        return None

    assert term_params("rewards", rew) == (["std"], ["power"], False)
    assert term_params("events", event) == (["max_vel_xy"], [], False)  # the env supplies `scale` itself
    assert describe_params("rewards", rew) == "weight, std, power (optional), fade_iterations (optional)"
    assert describe_params("events", event) == "interval_s, ramp_iterations, max_vel_xy"


def test_a_misspelled_or_missing_parameter_names_what_the_term_takes():
    terms = {"fall": mdp.term_fall} if hasattr(mdp, "term_fall") else dict(all_tasks()["locomotion"].termination_terms)
    name, fn = next(iter(terms.items()))
    required, optional, _ = term_params("terminations", fn)
    good = {p: 1.0 for p in required}
    assert term_table("terminations", {name: fn}, {name: good}, "t") == [(name, fn, good)]
    with pytest.raises(ConfigError, match=rf"task.terminations.{name} has no parameter 'nonsense': term '{name}'"):
        term_table("terminations", {name: fn}, {name: {**good, "nonsense": 1}}, "t")
    if required:
        with pytest.raises(ConfigError, match=rf"misses '{required[0]}'"):
            term_table("terminations", {name: fn}, {name: {k: v for k, v in good.items() if k != required[0]}}, "t")
    with pytest.raises(ConfigError, match="misses 'weight'"):
        term_table("rewards", {"alive": mdp.rew_alive}, {"alive": {}}, "t")
    with pytest.raises(ConfigError, match="must be a mapping"):
        term_table("rewards", {"alive": mdp.rew_alive}, {"alive": 3.0}, "t")


@pytest.mark.parametrize("task", sorted(all_tasks()))
def test_every_shipped_task_config_passes_the_check(task):
    cfg = compose_train(f"task={task}")
    check_task_terms(all_tasks()[task], cfg["task"])


@pytest.mark.parametrize("override,fragment", [
    ("task.terminations.fall.max_tilt_dg=70", "task.terminations.fall has no parameter 'max_tilt_dg': term 'fall' of "
                                              "task 'football' takes max_tilt_deg"),
    ("+task.terminations.fall.max_tilt_dg=70", "has no parameter 'max_tilt_dg'"),
    ("~task.rewards.alive.weight", "task.rewards.alive misses 'weight'"),
    ("task.terminations.nope.x=1", "task.terminations has no term called 'nope'"),
])
def test_the_train_command_refuses_a_bad_term_parameter_in_one_line(tmp_path, monkeypatch, capsys, override, fragment):
    from blinddex import train

    run_dir = tmp_path / "run"
    monkeypatch.setattr(sys, "argv", ["train", "task=football", "variant=privileged", "scale=smoke", "logger=none",
                                      f"run_dir={run_dir}", override])
    with pytest.raises(SystemExit) as exc:
        train.main()
    assert exc.value.code == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and fragment in err[0], err
    assert not run_dir.exists()
