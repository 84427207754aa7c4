"""Warm-starting a run's actor and critic from another run (`init_from=<run dir | checkpoint | prior>`).

The source may be a run of another task or variant: its networks are carried over through the two observation
layouts (each term's columns in the network's input, as checkpoints record them), one network at a time:

    first layer     the columns of every term both inputs hold are copied (a stacked term: into its newest frame;
                    its older frames, like every term only this run has, get zero columns, so at the start the
                    network reads what the source read from its newest frame; a source with a history of
                    several frames loses its older frames' weights, which its recorded layout does not place)
    constants       a source term this run lacks whose value is known here (`ABSENT_INPUTS`: walking's velocity
                    command, zero for a robot standing at an object) is folded into the first layer's bias: the
                    source normalized it to z = (c - mean) / (std + eps), so the bias gains W[:, cols] @ z
    other terms     a source term this run lacks and whose value is unknown is left out, which is the source's
                    output at that term's running mean (z = 0 contributes nothing)
    normalizer      each copied term's running mean and variance (into every frame of a stacked term), the count
                    of observations behind them; this run's own terms start at mean 0, variance 1
    the rest        hidden and output layers, and the actor's action std, copied as they are (a DAgger
                    student's std excepted: it imitates with its mean and never trains its std, so this run
                    keeps its own, `algo.init_noise_std`)

A source with this run's very layout (the same terms at the same newest-frame columns, the same input width: a
DAgger student carried into a PPO run of the same variant) is copied whole, every frame's columns and statistics.

A source that cannot be carried over is refused in one line (ConfigError): other hidden sizes, another action
dimension, no term in common, a term of another width, another normalizer eps, a critic without a recorded layout.
The estimator is not warm-started (its targets are the task's).

The normalizer keeps one count for all its columns, so the count carried over is capped at one iteration's
samples (`count_cap`: env.num_envs x algo.steps_per_env): this run's own terms (which start at mean 0, variance 1)
then reach their statistics within a few iterations instead of being held near the start by a long source run's
count, while the copied terms move only as far as this task's data differs from the source's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import torch
from torch import nn

from blinddex.algos.normalizer import EmpiricalNormalization
from blinddex.errors import ConfigError


PARTS = ("actor", "critic")
# source terms a new task lacks whose value there is known: walking's velocity command (m/s, m/s, rad/s) is
# zero for a robot that stands at its object
ABSENT_INPUTS: dict[str, float] = {"command": 0.0}
PRIOR_NAME = "prior"  # init_from=prior: the committed walking policy (blinddex.priors)


# ---------------------------------------------------------------------------- layouts and sources
@dataclass(frozen=True)
class InputLayout:
    """Where each term sits in a network's input: its newest-frame columns [start, stop); for a group with a
    history of K frames, the terms stacked over the frames and the width of one frame (older frames sit
    `frame_dim` columns apart, the newest last)."""

    terms: dict[str, tuple[int, int]]
    dim: int
    history: int = 1
    frame_dim: int = 0
    stacked: tuple[str, ...] = ()

    @classmethod
    def of_buffer(cls, buf) -> "InputLayout":
        """The layout of an env's observation group (`envs.groups.ObsBuffer`)."""
        return cls({k: (s.start, s.stop) for k, s in buf.layout.items()}, int(buf.dim), int(buf.group.history),
                   int(buf.frame_dim), tuple(buf.group.terms))

    @classmethod
    def of_record(cls, record: Mapping[str, Any], dim: int) -> "InputLayout":
        """A layout as checkpoints and priors record it (term -> [start, stop) of the newest frame)."""
        return cls({k: (int(v[0]), int(v[1])) for k, v in record.items()}, int(dim))

    def frames(self, term: str) -> list[slice]:
        """Every frame's columns of `term`, the newest first."""
        a, b = self.terms[term]
        k = self.history if term in self.stacked else 1
        return [slice(a - j * self.frame_dim, b - j * self.frame_dim) for j in range(k)]


@dataclass
class Source:
    """A trained policy to start from: its networks' state dicts and the layouts of their inputs."""

    path: str  # the file it was read from
    task: str
    variant: str
    iteration: int
    frames: int
    dims: dict[str, int]
    layouts: dict[str, dict[str, list[int]] | None]  # actor / critic -> the recorded layout (None: not recorded)
    states: dict[str, dict[str, Any]]  # actor / critic -> state dict (normalizer included)
    normalizer_eps: float | None = None  # as the source trained (None: not known; this run's is assumed)
    commit: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    learner: str = "ppo"  # what trained it (a prior: PPO); a "dagger" student's action std is its initial one

    def layout(self, part: str) -> InputLayout:
        key = "policy" if part == "actor" else "critic"
        record = self.layouts.get(part)
        if record is None:
            raise ConfigError(f"init_from={self.path} records no {part} input layout (a checkpoint written before "
                              f"layouts were recorded, without its run's config.yaml): warm-start the actor alone "
                              f"with init_from_parts=[actor]")
        return InputLayout.of_record(record, self.dims[key])


def resolve(init_from: str) -> Path:
    """The file `init_from` names: `prior` (the committed walking prior), a run directory (its checkpoint.pt) or a
    checkpoint / prior file; one ConfigError saying what is missing otherwise."""
    from blinddex import priors

    if init_from == PRIOR_NAME:
        return priors.prior_path(must_exist=True)
    p = Path(init_from).expanduser()  # relative to the directory training starts in
    if p.is_dir():
        if not (p / "checkpoint.pt").is_file():
            raise ConfigError(f"init_from={init_from}: the run directory has no checkpoint.pt (train it first)")
        return (p / "checkpoint.pt").absolute()
    if p.is_file():
        return p.absolute()
    raise ConfigError(f"init_from={init_from}: no such run directory or file (give a run directory, a "
                      f"checkpoint.pt, a prior file or `prior`)")


def load_source(path: Path) -> Source:
    """The Source of a checkpoint (with its run's config.yaml and git.txt where they lie beside it) or a prior."""
    from blinddex import priors
    from blinddex.checkpoint import Checkpoint
    from blinddex.errors import CheckpointError

    try:
        head = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # torch raises several types for truncated / garbage files
        raise ConfigError(f"init_from={path} is corrupt or unreadable ({type(exc).__name__}: {exc})") from None
    if isinstance(head, dict) and str(head.get("format", "")).startswith(priors.PRIOR_FORMAT.rsplit("-", 1)[0]):
        return priors.source_of(head, path)
    try:
        ckpt = Checkpoint.load(path)
    except CheckpointError as exc:
        raise ConfigError(f"init_from: {exc}") from None
    if "actor" not in ckpt.learner_state:
        raise ConfigError(f"init_from={path}: the checkpoint holds no actor")
    cfg = _run_config_beside(path)
    layouts: dict[str, Any] = {"actor": ckpt.policy_layout, "critic": ckpt.extra.get("critic_layout")}
    if layouts["critic"] is None and cfg is not None:
        layouts["critic"] = critic_layout_of_config(cfg, ckpt.dims.get("critic"))
    commit = None
    git = path.parent / "git.txt"
    if git.is_file():
        commit = git.read_text().strip() or None
    states = {"actor": ckpt.learner_state["actor"]}
    if "critic" in ckpt.learner_state:
        states["critic"] = ckpt.learner_state["critic"]
    return Source(str(path), ckpt.task, ckpt.variant, int(ckpt.iteration), int(ckpt.frames), dict(ckpt.dims),
                  layouts, states, float(cfg["algo"]["normalizer_eps"]) if cfg else None, commit,
                  learner=str(ckpt.learner))


def _run_config_beside(path: Path) -> dict[str, Any] | None:
    """The config.yaml of the run a checkpoint belongs to (None: a checkpoint alone)."""
    from blinddex.runs import read_run_config

    if not (path.parent / "config.yaml").is_file():
        return None
    try:
        return read_run_config(path.parent)
    except Exception:  # a foreign or corrupt file beside a checkpoint: treat the checkpoint as standing alone
        return None


def critic_layout_of_config(cfg: Mapping[str, Any], dim: int | None = None) -> dict[str, list[int]] | None:
    """The critic's input layout of a run's config (checkpoints written before the layout was recorded): one
    environment of that config is built and asked; None where this blinddex cannot build it any more, or builds
    a critic input of another width than the checkpoint's `dim` (the task's critic terms changed since)."""
    from blinddex.checkpoint import layout_record
    from blinddex.envs import make_env
    from blinddex.errors import BlindDexError

    try:
        env = make_env(dict(cfg), num_envs=1, seed=0, nthread=1)
    except (BlindDexError, KeyError, TypeError, ValueError):
        return None
    try:
        if dim is not None and int(env.observation_spec["critic"].shape[-1]) != int(dim):
            return None
        return layout_record(env.critic_layout)
    finally:
        env.close()


# ---------------------------------------------------------------------------- mapping one network
def _input_modules(net: nn.Module) -> tuple[str, EmpiricalNormalization, str]:
    """The input normalizer's name and module, and the first linear layer's name."""
    norm_name, norm, first = None, None, None
    for name, m in net.named_modules():
        if isinstance(m, EmpiricalNormalization) and norm is None:
            norm_name, norm = name, m
        if isinstance(m, nn.Linear) and first is None:
            first = name
    if norm is None or first is None:
        raise ValueError("the network has no input normalizer or no linear layer")
    return norm_name, norm, first


def _sizes(state: Mapping[str, torch.Tensor], linear_keys: list[str]) -> list[int]:
    """The out-sizes of the linear layers (hidden sizes, then the output) in a state dict."""
    return [int(state[k].shape[0]) for k in linear_keys if k in state]


def map_network(net: nn.Module, src_state: Mapping[str, torch.Tensor], src: InputLayout, dst: InputLayout,
                part: str = "actor", src_eps: float | None = None, origin: str = "the source",
                constants: Mapping[str, float] = ABSENT_INPUTS, count_cap: int | None = None) -> dict[str, list[str]]:
    """Load `src_state` (a network of the same kind trained on the input `src`) into `net` (input `dst`),
    column by column as the module docstring says. Returns the terms copied, folded into the bias, left out,
    and zeroed (this run's own)."""
    norm_name, norm, first = _input_modules(net)
    state = net.state_dict()
    linear_keys = [f"{n}.weight" for n, m in net.named_modules() if isinstance(m, nn.Linear)]
    if set(src_state) != set(state):
        raise ConfigError(f"init_from={origin}: its {part} is another kind of network (parameters "
                          f"{sorted(set(src_state) ^ set(state))[:4]} differ)")
    want, have = _sizes(state, linear_keys), _sizes(src_state, linear_keys)
    if want[-1] != have[-1]:
        raise ConfigError(f"init_from={origin} cannot be mapped: its {part} outputs {have[-1]} values, this run's "
                          f"{want[-1]} (another action dimension)" if part == "actor" else
                          f"init_from={origin} cannot be mapped: its {part} outputs {have[-1]} values, this run's "
                          f"{want[-1]}")
    if want[:-1] != have[:-1]:
        key = "actor_hidden" if part == "actor" else "critic_hidden"
        raise ConfigError(f"init_from={origin} cannot be mapped: its {part} has hidden sizes {have[:-1]}, this "
                          f"run's {want[:-1]} (algo.{key})")
    eps = float(norm.eps)
    if src_eps is not None and abs(src_eps - eps) > 1e-12:
        raise ConfigError(f"init_from={origin} cannot be mapped: it normalized its inputs with eps {src_eps:g}, this "
                          f"run with {eps:g} (algo.normalizer_eps)")
    if int(src_state[f"{first}.weight"].shape[1]) != src.dim:
        raise ConfigError(f"init_from={origin}: its {part} reads {src_state[f'{first}.weight'].shape[1]} inputs, "
                          f"its recorded layout {src.dim}")
    inputs = int(src_state[f"{first}.weight"].shape[1])
    beyond = [t for t, (_, stop) in src.terms.items() if stop > inputs]
    if beyond:
        raise ConfigError(f"init_from={origin}: its {part} reads {inputs} inputs, but its layout places "
                          f"{', '.join(beyond)} beyond them")
    shared = [t for t in dst.terms if t in src.terms]
    for t in shared:
        wd, ws = dst.terms[t][1] - dst.terms[t][0], src.terms[t][1] - src.terms[t][0]
        if wd != ws:
            raise ConfigError(f"init_from={origin} cannot be mapped: its {part} term {t} has {ws} columns, this "
                              f"run's {wd}")
    if not shared:
        raise ConfigError(f"init_from={origin} cannot be mapped: its {part} ({', '.join(src.terms)}) and this run's "
                          f"({', '.join(dst.terms)}) share no observation term")

    w_src, b_src = src_state[f"{first}.weight"].float(), src_state[f"{first}.bias"].float()
    mean_src, var_src = src_state[f"{norm_name}.mean"].float(), src_state[f"{norm_name}.var"].float()
    w = torch.zeros(w_src.shape[0], dst.dim)
    mean, var = state[f"{norm_name}.mean"].clone().float(), state[f"{norm_name}.var"].clone().float()
    mean.zero_()
    var.fill_(1.0)
    bias = b_src.double().clone()
    same = src.terms == dst.terms and src.dim == dst.dim  # this run's very layout: every frame copied as it was
    if same:
        w, mean, var = w_src.clone(), mean_src.clone(), var_src.clone()
    for t in () if same else shared:
        s = slice(*src.terms[t])
        w[:, slice(*dst.terms[t])] = w_src[:, s]
        for f in dst.frames(t):
            mean[f], var[f] = mean_src[s], var_src[s]
    folded, dropped = [], []
    for t, (a, b) in src.terms.items():
        if t in dst.terms:
            continue
        if t not in constants:
            dropped.append(t)
            continue
        # the source normalized the constant c to z = (c - mean) / (std + eps): its columns added W[:, cols] @ z
        m, sd = mean_src[a:b].double(), var_src[a:b].double().sqrt()
        z = (float(constants[t]) - m) / (sd + eps)
        bias += w_src[:, a:b].double() @ z
        folded.append(t)
    new = {k: v.clone() for k, v in src_state.items()}
    new[f"{first}.weight"], new[f"{first}.bias"] = w, bias.float()
    new[f"{norm_name}.mean"], new[f"{norm_name}.var"] = mean, var
    if count_cap is not None:  # see the module docstring: one count weighs every column
        new[f"{norm_name}.count"] = src_state[f"{norm_name}.count"].clamp(max=int(count_cap))
    for k, v in state.items():  # dtypes and devices as this run's
        new[k] = new[k].to(dtype=v.dtype, device=v.device)
    net.load_state_dict(new)
    return {"copied": shared, "folded": folded, "left_out": dropped,
            "zero": [t for t in dst.terms if t not in src.terms]}


# ---------------------------------------------------------------------------- the runner's hook
def check_parts(parts) -> tuple[str, ...]:
    parts = tuple(parts or ())
    bad = [p for p in parts if p not in PARTS]
    if bad or not parts or len(set(parts)) != len(parts):
        raise ConfigError(f"init_from_parts={list(parts)} is not allowed: a non-empty list of distinct names from "
                          f"{', '.join(PARTS)}")
    return parts


def warm_start(nets, env, source: Source, parts=PARTS, count_cap: int | None = None) -> dict[str, Any]:
    """Carry `source`'s networks into `nets` (the `algos.ppo.Networks` of a run on `env`); the record config.yaml
    keeps (`init_from_resolved`)."""
    parts = check_parts(parts)
    layouts = {"actor": InputLayout.of_buffer(env.buffers["policy"]),
               "critic": InputLayout.of_buffer(env.buffers["critic"])}
    record: dict[str, Any] = {"path": source.path, "task": source.task, "variant": source.variant,
                              "iteration": source.iteration, "frames": source.frames, "commit": source.commit,
                              "parts": list(parts)}
    modules = {"actor": nets.actor, "critic": nets.critic}
    planned = []
    for part in parts:  # every part is checked before any is changed
        if part not in source.states:
            raise ConfigError(f"init_from={source.path} holds no {part}: warm-start "
                              f"init_from_parts=[{', '.join(p for p in parts if p != part)}] alone")
        planned.append((part, source.layout(part)))
    backup = {p: {k: v.clone() for k, v in modules[p].state_dict().items()} for p in parts}
    built_std = nets.std.state_independent_scale.detach().clone()
    try:
        for part, src_layout in planned:
            record[part] = map_network(modules[part], source.states[part], src_layout, layouts[part], part,
                                       source.normalizer_eps, source.path, count_cap=count_cap)
        if "actor" in parts and source.learner == "dagger":  # its std never trained: this run's own
            with torch.no_grad():
                nets.std.state_independent_scale.copy_(built_std)
            record["action_std"] = "this run's algo.init_noise_std (a DAgger student never trains its std)"
    except ConfigError:
        for p in parts:  # a refused mapping leaves the networks as they were built
            modules[p].load_state_dict(backup[p])
        raise
    return record


def apply_init_from(cfg: Mapping[str, Any], nets, env, mode: str, run_dir: Path) -> dict[str, Any]:
    """The runner's hook (after the networks are made, before the learner is built): warm-start `nets` from
    `init_from` in a new run and return the config with `init_from_resolved`. A resumed run's checkpoint wins:
    init_from is not applied again (a run that stopped before its first checkpoint restarts from iteration 0, so
    it is). With init_from unset nothing happens."""
    cfg = dict(cfg)
    if mode == "resume" and (run_dir / "checkpoint.pt").exists():
        from blinddex.runs import read_run_config

        before = read_run_config(run_dir).get("init_from_resolved")
        if before is not None:
            cfg["init_from_resolved"] = before  # what the run started from stays recorded
        return cfg
    if not cfg.get("init_from"):
        return cfg
    source = load_source(resolve(str(cfg["init_from"])))
    cap = int(cfg["env"]["num_envs"]) * int(cfg["algo"]["steps_per_env"])  # one iteration's samples
    cfg["init_from_resolved"] = warm_start(nets, env, source, cfg.get("init_from_parts", PARTS), count_cap=cap)
    return cfg


def describe(cfg: Mapping[str, Any], resumed: bool = False) -> str:
    """One line for train.log: what a run was warm-started from and how its inputs were mapped."""
    if resumed:
        return f"init_from={cfg['init_from']} is not applied: the run resumes from its checkpoint"
    record = cfg["init_from_resolved"]
    parts = []
    for part in PARTS:
        if part in record:
            r = record[part]
            parts.append(f"{part}: copied {', '.join(r['copied'])}"
                         + (f"; folded {', '.join(r['folded'])} into the bias" if r["folded"] else "")
                         + (f"; left out {', '.join(r['left_out'])}" if r["left_out"] else "")
                         + (f"; new {', '.join(r['zero'])}" if r["zero"] else ""))
    return (f"warm-started from {record['path']} ({record['task']}/{record['variant']}, iteration "
            f"{record['iteration']}): " + " | ".join(parts))
