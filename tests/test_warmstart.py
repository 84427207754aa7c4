"""init_from: warm-starting actor and critic through the observation layouts (algos/warmstart.py), and the walking
prior (priors.py)."""

from __future__ import annotations

import contextlib
import shutil

import pytest
import torch
import yaml
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from conftest import TINY, assert_clean_error, call, compose_train, train_here
from blinddex.algos.ppo import make_networks
from blinddex.algos.warmstart import InputLayout, Source, load_source, map_network, resolve, warm_start
from blinddex.errors import ConfigError

EPS = TINY["normalizer_eps"]


def _loc(nets, x: torch.Tensor) -> torch.Tensor:
    """The actor's deterministic action (its mean) for inputs x."""
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        return nets.actor(TensorDict({"policy": x}, batch_size=[x.shape[0]]))["loc"]


def _value(nets, x: torch.Tensor) -> torch.Tensor:
    with torch.no_grad():
        return nets.critic(TensorDict({"critic": x}, batch_size=[x.shape[0]]))["state_value"]


def _randomized(nets, seed: int = 0):
    """Networks with random weights, action std and normalizer statistics (a 'trained' source)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in [*nets.actor.parameters(), *nets.critic.parameters()]:
            p.copy_(torch.randn(p.shape, generator=g) * 0.5 + (0.3 if p.ndim == 1 else 0.0))
        nets.std.state_independent_scale.copy_(0.2 + torch.rand(nets.std.state_independent_scale.shape, generator=g))
        for norm in (nets.actor_norm, nets.critic_norm):
            norm.mean.copy_(torch.randn(norm.mean.shape, generator=g))
            norm.var.copy_(0.1 + torch.rand(norm.var.shape, generator=g) * 3)
            norm.count.fill_(1234)
    return nets


# source input: a (2 columns), command (3), b (1), gone (1): 7 columns
SRC = InputLayout({"a": (0, 2), "command": (2, 5), "b": (5, 6), "gone": (6, 7)}, 7)
# this run's input: 2 frames of (b, a, c) (5 columns each; the newest at 5..10) and a current term d: 11 columns
DST = InputLayout({"b": (5, 6), "a": (6, 8), "c": (8, 10), "d": (10, 11)}, 11, history=2, frame_dim=5,
                  stacked=("b", "a", "c"))


def test_columns_of_shared_terms_are_copied_the_others_zero_and_the_command_folded_into_the_bias():
    src = _randomized(make_networks(7, 7, 3, TINY))
    # the command's statistics by hand: mean (0.5, -1, 2), std (2, 1, 0.5)
    with torch.no_grad():
        src.actor_norm.mean[2:5] = torch.tensor([0.5, -1.0, 2.0])
        src.actor_norm.var[2:5] = torch.tensor([4.0, 1.0, 0.25])
    dst = make_networks(11, 11, 3, TINY)
    state = {k: v.clone() for k, v in src.actor.state_dict().items()}
    summary = map_network(dst.actor, state, SRC, DST, "actor", EPS)
    assert summary == {"copied": ["b", "a"], "folded": ["command"], "left_out": ["gone"], "zero": ["c", "d"]}

    first = lambda nets: [m for m in nets.actor.modules() if isinstance(m, torch.nn.Linear)]  # noqa: E731
    ws, wd = first(src)[0].weight, first(dst)[0].weight
    assert torch.equal(wd[:, 6:8], ws[:, 0:2]) and torch.equal(wd[:, 5:6], ws[:, 5:6])
    others = [c for c in range(11) if c not in (5, 6, 7)]
    assert torch.equal(wd[:, others], torch.zeros(wd.shape[0], len(others)))
    # the walker saw command 0 normalized to z = (0 - mean) / (std + eps): z = (-0.5/2.01, 1/1.01, -2/0.51)
    z = torch.tensor([-0.5 / 2.01, 1.0 / 1.01, -2.0 / 0.51], dtype=torch.float64)
    want = first(src)[0].bias.double() + ws[:, 2:5].double() @ z
    torch.testing.assert_close(first(dst)[0].bias.double(), want, rtol=0, atol=1e-6)
    for a, b in zip(first(src)[1:], first(dst)[1:]):  # hidden and output layers as they were
        assert torch.equal(a.weight, b.weight) and torch.equal(a.bias, b.bias)
    assert torch.equal(dst.action_std(), src.action_std())
    # normalizer: copied per term, into both frames of a stacked term; this run's own terms at mean 0, var 1
    m, v = dst.actor_norm.mean, dst.actor_norm.var
    for cols in ((6, 8), (1, 3)):  # a: newest and older frame
        assert torch.equal(m[cols[0]:cols[1]], src.actor_norm.mean[0:2])
        assert torch.equal(v[cols[0]:cols[1]], src.actor_norm.var[0:2])
    assert torch.equal(m[[5, 0]], src.actor_norm.mean[[5, 5]])
    assert torch.equal(m[[3, 4, 8, 9, 10]], torch.zeros(5)) and torch.equal(v[[3, 4, 8, 9, 10]], torch.ones(5))
    assert int(dst.actor_norm.count) == 1234

    # the same actions: this run's input (anything in its older frame and own terms) against the source's with
    # the command at 0 and the left-out term at its mean
    g = torch.Generator().manual_seed(1)
    x = torch.randn(16, 11, generator=g) * 3
    xs = torch.empty(16, 7)
    xs[:, 0:2], xs[:, 2:5], xs[:, 5:6] = x[:, 6:8], 0.0, x[:, 5:6]
    xs[:, 6] = src.actor_norm.mean[6]
    torch.testing.assert_close(_loc(dst, x), _loc(src, xs), rtol=0, atol=1e-5)


def test_a_source_with_this_runs_very_layout_is_copied_whole_older_frames_included():
    """A DAgger student carried into PPO of its variant: the same stacked input, so the older frames' columns and
    statistics come too and the actor acts as the source on any input (the newest-frame mapping would zero them)."""
    src = _randomized(make_networks(11, 11, 3, TINY))
    dst = make_networks(11, 11, 3, TINY)
    same = InputLayout(dict(DST.terms), 11)  # as a checkpoint records it: newest-frame columns and the width
    summary = map_network(dst.actor, {k: v.clone() for k, v in src.actor.state_dict().items()}, same, DST, "actor",
                          EPS)
    assert summary["copied"] == ["b", "a", "c", "d"] and not summary["zero"]
    assert torch.equal(dst.actor_norm.mean, src.actor_norm.mean) and torch.equal(dst.actor_norm.var, src.actor_norm.var)
    x = torch.randn(16, 11, generator=torch.Generator().manual_seed(2)) * 3
    torch.testing.assert_close(_loc(dst, x), _loc(src, x), rtol=0, atol=1e-6)
    wider = InputLayout({**DST.terms, "e": (11, 12)}, 12)  # one more term: mapped term by term, as before
    src12 = _randomized(make_networks(12, 11, 3, TINY))
    other = make_networks(11, 11, 3, TINY)
    map_network(other.actor, {k: v.clone() for k, v in src12.actor.state_dict().items()}, wider, DST, "actor", EPS)
    first = [m for m in other.actor.modules() if isinstance(m, torch.nn.Linear)][0].weight
    assert torch.equal(first[:, 0:5], torch.zeros(first.shape[0], 5))  # its older frame zero


def test_the_carried_normalizer_count_is_capped_at_one_iteration_of_samples():
    """A long source's count would hold this run's own terms near mean 0, variance 1 for thousands of iterations;
    capped, a new term's mean reaches half its data's after one iteration's samples."""
    src = _randomized(make_networks(7, 7, 3, TINY))
    with torch.no_grad():
        src.actor_norm.count.fill_(10_000_000)
    dst = make_networks(11, 11, 3, TINY)
    map_network(dst.actor, {k: v.clone() for k, v in src.actor.state_dict().items()}, SRC, DST, "actor", EPS,
                count_cap=512)
    assert int(dst.actor_norm.count) == 512
    dst.actor_norm.update(torch.full((512, 11), 4.0))
    assert float(dst.actor_norm.mean[8]) == pytest.approx(2.0)  # term "c" (new here, newest frame): halfway to 4.0
    uncapped = make_networks(11, 11, 3, TINY)
    map_network(uncapped.actor, {k: v.clone() for k, v in src.actor.state_dict().items()}, SRC, DST, "actor", EPS)
    assert int(uncapped.actor_norm.count) == 10_000_000


@pytest.mark.parametrize("change,fragment", [
    (dict(actor_hidden=[32, 64]), "hidden sizes [64, 64], this run's [32, 64] (algo.actor_hidden)"),
    (dict(action=4), "outputs 3 values, this run's 4 (another action dimension)"),
    (dict(normalizer_eps=1e-3), "eps 0.01, this run with 0.001"),
    (dict(layout=InputLayout({"x": (0, 11)}, 11)), "share no observation term"),
    (dict(layout=InputLayout({"a": (0, 3), "x": (3, 11)}, 11)), "term a has 2 columns, this run's 3"),
])
def test_a_layout_that_cannot_be_mapped_is_refused_in_one_line_and_changes_nothing(change, fragment):
    src = _randomized(make_networks(7, 7, 3, TINY))
    algo = {**TINY, **{k: v for k, v in change.items() if k in TINY}}
    dst = make_networks(11, 11, change.get("action", 3), algo)
    before = {k: v.clone() for k, v in dst.actor.state_dict().items()}
    with pytest.raises(ConfigError, match=None) as exc:
        map_network(dst.actor, src.actor.state_dict(), SRC, change.get("layout", DST), "actor", EPS, "walker.pt")
    assert fragment in str(exc.value) and "walker.pt" in str(exc.value) and "\n" not in str(exc.value)
    assert all(torch.equal(v, dst.actor.state_dict()[k]) for k, v in before.items())


def test_a_refused_critic_leaves_the_actor_as_it_was_built(tmp_path):
    src = _randomized(make_networks(7, 7, 3, TINY))
    source = Source("walker.pt", "locomotion", "imu_pe", 1, 1, {"policy": 7, "critic": 7, "action": 3},
                    {"actor": {k: list(v) for k, v in SRC.terms.items()}, "critic": None},
                    {"actor": src.actor.state_dict(), "critic": src.critic.state_dict()}, EPS)

    class Buf:  # the two attributes of envs.groups.ObsBuffer that InputLayout.of_buffer reads, and the group's
        def __init__(self):
            self.layout = {k: slice(*v) for k, v in DST.terms.items()}
            self.dim, self.frame_dim = DST.dim, DST.frame_dim
            self.group = type("G", (), {"history": 2, "terms": DST.stacked})()

    env = type("Env", (), {"buffers": {"policy": Buf(), "critic": Buf()}})()
    dst = make_networks(11, 11, 3, TINY)
    before = {k: v.clone() for k, v in dst.actor.state_dict().items()}
    with pytest.raises(ConfigError, match=r"records no critic input layout.*init_from_parts=\[actor\]"):
        warm_start(dst, env, source, ["actor", "critic"])
    assert all(torch.equal(v, dst.actor.state_dict()[k]) for k, v in before.items())
    assert warm_start(dst, env, source, ["actor"])["actor"]["copied"] == ["b", "a"]
    with pytest.raises(ConfigError, match="init_from_parts"):
        warm_start(dst, env, source, ["actr"])


def test_a_dagger_students_untrained_std_is_not_carried_a_ppo_actors_is():
    """A DAgger student imitates with its mean and never trains its std: warm-started from one, the actor keeps
    this run's initial std (and says so); from a PPO actor it takes the source's, which PPO trained."""
    src = _randomized(make_networks(11, 11, 3, TINY))

    class Buf:  # the attributes of envs.groups.ObsBuffer that InputLayout.of_buffer reads
        def __init__(self):
            self.layout = {k: slice(*v) for k, v in DST.terms.items()}
            self.dim, self.frame_dim = DST.dim, DST.frame_dim
            self.group = type("G", (), {"history": 2, "terms": DST.stacked})()

    env = type("Env", (), {"buffers": {"policy": Buf(), "critic": Buf()}})()
    layout = {k: list(v) for k, v in DST.terms.items()}
    for learner, std_from in (("dagger", "built"), ("ppo", "source")):
        source = Source("student.pt", "football", "distilled", 500, 1, {"policy": 11, "critic": 11, "action": 3},
                        {"actor": layout, "critic": None}, {"actor": src.actor.state_dict()}, EPS, learner=learner)
        dst = make_networks(11, 11, 3, TINY)
        built = dst.action_std().clone()
        record = warm_start(dst, env, source, ["actor"])
        want = built if std_from == "built" else src.action_std()
        assert torch.equal(dst.action_std(), want) and not torch.equal(built, src.action_std())
        assert ("action_std" in record) == (learner == "dagger")
        x = torch.randn(8, 11, generator=torch.Generator().manual_seed(3))
        torch.testing.assert_close(_loc(dst, x), _loc(src, x), rtol=0, atol=1e-6)  # the mean: the source's


def test_init_from_names_a_run_a_file_or_the_prior(tmp_path, monkeypatch):
    from blinddex import priors

    with pytest.raises(ConfigError, match="no such run directory or file"):
        resolve(str(tmp_path / "nowhere"))
    with pytest.raises(ConfigError, match="has no checkpoint.pt"):
        resolve(str(tmp_path))
    monkeypatch.setattr(priors, "PRIORS_DIR", tmp_path / "priors")
    with pytest.raises(ConfigError, match=r"priors/g1_walking.pt is not there.*python -m blinddex.priors make run="):
        resolve("prior")
    (tmp_path / "garbage.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ConfigError, match="corrupt or unreadable"):
        load_source(tmp_path / "garbage.pt")


# ---------------------------------------------------------------------------- runs
@contextlib.contextmanager
def _set_up(cfg):
    """A Runner's `setup` (env, networks, init_from, learner), without training; closed afterwards."""
    from blinddex.runner import Runner

    runner = Runner(cfg)
    runner.setup()
    try:
        yield runner
    finally:
        runner.env.close()
        runner._lock.release()


def _walker_input(fb_obs: torch.Tensor, fb_layout, walk_layout, dim: int) -> torch.Tensor:
    """The walker's input holding the football observation's newest frame of every walking term, command 0."""
    x = torch.zeros(fb_obs.shape[0], dim)
    for term, (a, b) in walk_layout.items():
        if term != "command":
            x[:, a:b] = fb_obs[:, fb_layout[term]]
    return x


SAME_START = ("task.init.joint_pos_noise=0.0", "task.init.base_vel_noise=0.0", "task.domain_randomization={}",
              "task.noise={}", "task.episode_s=6.0", "env.nthread=1")


def test_a_football_actor_warm_started_from_a_walker_acts_and_stands_as_the_walker(smoke_runs, tmp_path):
    from blinddex.checkpoint import Checkpoint
    from blinddex.envs import make_env
    from blinddex.evaluate import run_episodes

    walker_dir = smoke_runs("locomotion", "imu_pe")
    ckpt = Checkpoint.load(walker_dir / "checkpoint.pt")
    wcfg = yaml.safe_load((walker_dir / "config.yaml").read_text())
    walker = ckpt.networks(wcfg["algo"], critic=True)
    cfg = compose_train("task=football", "variant=privileged", f"run_dir={tmp_path / 'fb'}", f"init_from={walker_dir}",
                        "algo.lr=0.0", "train.precision=fp32")
    with _set_up(cfg) as runner:
        nets, env = runner.learner.nets, runner.env
        record = runner.cfg["init_from_resolved"]
        assert record["actor"]["folded"] == ["command"] and record["actor"]["zero"] == ["object_state"]
        assert {"base_lin_vel", "base_height", "feet_contact"} <= set(record["critic"]["copied"])
        # the shared inputs: football observations of a few random steps, the walking terms as a walking env has them
        td = env.reset()
        g = torch.Generator().manual_seed(0)
        obs = []
        for _ in range(6):
            td["action"] = 0.5 * torch.randn(env.action_spec.shape, generator=g)
            td = env.step_and_maybe_reset(td)[1]
            obs.append((td["policy"].clone(), td["critic"].clone()))
        for policy, critic in obs:
            xw = _walker_input(policy, env.policy_layout, ckpt.policy_layout, ckpt.dims["policy"])
            torch.testing.assert_close(_loc(nets, policy), _loc(walker, xw), rtol=0, atol=1e-5)
            xc = _walker_input(critic, env.critic_layout, ckpt.extra["critic_layout"], ckpt.dims["critic"])
            torch.testing.assert_close(_value(nets, critic), _value(walker, xc), rtol=0, atol=1e-5)
        assert torch.equal(nets.action_std(), walker.action_std())
        actor = nets.actor

    # in simulation: the same robot start, no pushes, no noise, a standing command; the ball 3 m away; the
    # walking task's fall thresholds: the football robot stands as long as the walker
    walk = compose_train("task=locomotion", "variant=imu_pe", *SAME_START, "task.commands.standing_prob=1.0",
                         "task.events.push=null")
    football = compose_train("task=football", "variant=privileged", *SAME_START, "task.ball.spawn.x=[3.0,3.1]",
                             "task.terminations.fall.max_tilt_deg=70.0", "task.terminations.fall.min_base_height=0.35")
    lengths = {}
    for name, c, policy in (("walk", walk, walker.actor), ("football", football, actor)):
        e = make_env(c, num_envs=6, seed=0, nthread=1)
        try:
            lengths[name] = run_episodes(e, policy, 6)[0]["length"].float().mean().item()
        finally:
            e.close()
    assert lengths["walk"] < 6.0 / 0.02, lengths  # the 2-iteration walker falls: its fall time is what is compared
    assert abs(lengths["football"] - lengths["walk"]) <= 0.06 * lengths["walk"], lengths


def test_a_warm_started_run_records_its_source_and_a_resumed_one_never_applies_it_again(smoke_runs, tmp_path):
    from blinddex.checkpoint import Checkpoint
    from blinddex.runs import read_run_config

    source = smoke_runs.copy(smoke_runs("locomotion", "imu_pe"), tmp_path / "walker")
    run_dir = tmp_path / "fb"
    args = ("task=football", "variant=privileged", f"run_dir={run_dir}", f"init_from={source}", "algo.lr=0.0",
            "algo.schedule=fixed", "train.precision=fp32", "eval.enabled=false")
    train_here(compose_train(*args))
    cfg = read_run_config(run_dir)
    rec = cfg["init_from_resolved"]
    assert (rec["path"], rec["task"], rec["variant"], rec["parts"]) == (
        str(source / "checkpoint.pt"), "locomotion", "imu_pe", ["actor", "critic"])
    assert "warm-started from" in (run_dir / "train.log").read_text()
    # at learning rate 0 the trained run's hidden and output layers are still the walker's
    walker = Checkpoint.load(source / "checkpoint.pt").learner_state["actor"]
    trained = Checkpoint.load(run_dir / "checkpoint.pt")
    assert trained.extra["critic_layout"]["object_state"]
    first, norm = "module.0.module.0.module.1.0.", "module.0.module.0.module.0."  # the input layer, the normalizer
    kept = [k for k in walker if not k.startswith((first, norm))]
    assert len(kept) == 5  # two layers' weights and biases, and the action std
    assert all(torch.equal(trained.learner_state["actor"][k], walker[k]) for k in kept)

    shutil.rmtree(source)  # resuming needs no source: the checkpoint wins
    train_here(compose_train(*args, "train.iterations=3"))
    resumed = read_run_config(run_dir)
    assert resumed["init_from_resolved"] == rec
    assert not any("init_from" in k for h in resumed.get("history", []) for k in h["changed"])
    log = (run_dir / "train.log").read_text()
    assert log.count("warm-started from") == 1 and "is not applied: the run resumes from its checkpoint" in log
    assert Checkpoint.load(run_dir / "checkpoint.pt").iteration == 3


def test_an_unmappable_init_from_is_one_line_and_leaves_no_run_directory(smoke_runs, tmp_path, monkeypatch):
    from blinddex import priors

    walker = smoke_runs("locomotion", "imu_pe")
    run_dir = tmp_path / "fb"
    proc = call("blinddex.train", "task=football", "variant=privileged", "scale=smoke", "logger=none",
                f"run_dir={run_dir}", f"init_from={walker}", "algo.actor_hidden=[16,16]", cwd=tmp_path)
    assert_clean_error(proc, f"init_from={walker / 'checkpoint.pt'} cannot be mapped", "hidden sizes [32, 32]")
    assert proc.returncode == 2 and not run_dir.exists()
    monkeypatch.setattr(priors, "PRIORS_DIR", tmp_path / "priors")  # a fresh clone before the prior is committed
    proc = call("blinddex.train", "task=football", "variant=privileged", "scale=smoke", "logger=none",
                f"run_dir={run_dir}", "init_from=prior", cwd=tmp_path)
    assert_clean_error(proc, "init_from=prior: priors/g1_walking.pt is not there", "python -m blinddex.priors make")
    assert proc.returncode == 2 and not run_dir.exists()


def test_the_critic_layout_of_an_older_checkpoint_comes_from_its_run_config(smoke_runs, tmp_path):
    from blinddex.checkpoint import Checkpoint

    run = smoke_runs.copy(smoke_runs("locomotion", "imu_pe"), tmp_path / "walker")
    ckpt = Checkpoint.load(run / "checkpoint.pt")
    recorded = ckpt.extra.pop("critic_layout")
    ckpt.save(run / "checkpoint.pt")
    assert load_source(run / "checkpoint.pt").layouts["critic"] == recorded


def test_the_prior_is_made_from_a_walking_run_and_warm_starts_as_the_run_does(smoke_runs, tmp_path, monkeypatch):
    from blinddex import priors

    walker = smoke_runs("locomotion", "imu_pe")
    out = tmp_path / "priors"
    proc = call("blinddex.priors", "make", f"run={walker}", f"out={out}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    pt, meta = out / "g1_walking.pt", yaml.safe_load((out / "g1_walking.yaml").read_text())
    assert meta["commit"] == (walker / "git.txt").read_text().strip() and meta["iteration"] == 2
    assert meta["evaluation"]["episodes"] == 8 and "python -m blinddex.train task=locomotion" in meta["command"]
    assert meta["bytes"] == pt.stat().st_size <= priors.MAX_BYTES
    state = torch.load(pt, weights_only=False)
    assert set(state["states"]) == {"actor", "critic"} and "optimizer" not in str(list(state))
    monkeypatch.setattr(priors, "PRIORS_DIR", out)
    a, b = load_source(resolve("prior")), load_source(walker / "checkpoint.pt")
    assert (a.layouts, a.dims, a.normalizer_eps) == (b.layouts, b.dims, b.normalizer_eps)
    assert all(torch.equal(a.states[p][k], v) for p in ("actor", "critic") for k, v in b.states[p].items())
    # refusals: another task, an unknown key
    fb = smoke_runs("football", "privileged")
    assert_clean_error(call("blinddex.priors", "make", f"run={fb}", f"out={out}", cwd=tmp_path),
                       "the walking prior comes from a locomotion run")
    assert_clean_error(call("blinddex.priors", "make", f"run={walker}", "evalution=x", cwd=tmp_path),
                       "unknown key 'evalution'", "keys: action, run, evaluation, command, out")


def test_a_paper_sized_walking_prior_fits_in_8_mb(smoke_runs):
    import io

    from blinddex import priors
    from blinddex.checkpoint import Checkpoint

    dims = Checkpoint.load(smoke_runs("locomotion", "imu_pe") / "checkpoint.pt").dims
    from blinddex.config import CONF_DIR

    paper = {**TINY, **yaml.safe_load((CONF_DIR / "algo" / "ppo.yaml").read_text())}  # scale=paper keeps its sizes
    nets = make_networks(dims["policy"], dims["critic"], dims["action"], paper)
    buf = io.BytesIO()
    torch.save({"states": {"actor": nets.actor.state_dict(), "critic": nets.critic.state_dict()}}, buf)
    assert len(buf.getvalue()) <= priors.MAX_BYTES


def test_the_committed_walking_prior_matches_its_record_and_warm_starts_every_object_task(tmp_path):
    """priors/g1_walking.pt is the file its yaml describes (sha256), and it still maps onto the privileged actor
    and critic of football, skateboard and suitcase (the prior is replaced when a layout change breaks this)."""
    import hashlib

    import yaml

    from blinddex import priors

    pt = priors.PRIORS_DIR / "g1_walking.pt"
    record = yaml.safe_load((priors.PRIORS_DIR / "g1_walking.yaml").read_text())
    assert hashlib.sha256(pt.read_bytes()).hexdigest() == record["sha256"]
    assert record["task"] == "locomotion" and record["evaluation"]["episodes"] == 4096
    for task in ("football", "skateboard", "suitcase"):
        cfg = compose_train(f"task={task}", "variant=privileged", "init_from=prior", "env.num_envs=2",
                            "algo.actor_hidden=[1024,512,256]", "algo.critic_hidden=[1024,512,256]",
                            f"run_dir={tmp_path / task}")
        with _set_up(cfg) as runner:
            got = runner.cfg["init_from_resolved"]
            assert got["task"] == "locomotion" and "q_rel" in got["actor"]["copied"], got
            assert got["actor"]["folded"] == ["command"]
