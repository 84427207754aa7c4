"""Export a trained run for deployment: `policy.onnx`, `estimator.onnx` and `deploy.yaml`.

    python -m blinddex.export run=runs/locomotion/imu_pe/seed0 [checkpoint=<file>] [out=<dir>]

- `policy.onnx`: input `obs` (B, policy_dim) -> output `actions` (B, action_dim), the deterministic mean action;
  the observation normalizer's statistics are in the graph: (obs - mean) / (std + eps) feeds the MLP.
- `estimator.onnx`: input `obs` (the same vector the policy reads) -> output `estimate` (B, target_dim) in the
  targets' own units: its input normalizer and the target de-standardization (out * (std + eps) + mean) are in
  the graph.
- `deploy.yaml` (also, as JSON, the `blinddex_deploy` metadata entry of both ONNX files): everything needed to
  run the policy on a G1 — joint names in actuator order, Kp, Kd, effort limits, default pose, action scale,
  control and physics rates, the observation terms with their order, sizes and noise-free definitions, the
  history K and its ordering, the last-action convention, the +SE wiring and the +VS outputs.
  `python -m blinddex.play run=<dir> onnx=true` runs these files in plain MuJoCo from deploy.yaml alone.

Needs the optional `onnx` extra (`pip install -e ".[onnx]"`: onnx, onnxscript, onnxruntime).
"""

from __future__ import annotations

import copy
import inspect
import json
import sys
from pathlib import Path
from typing import Any, Mapping

import torch
import yaml
from torch import nn

from blinddex.errors import BlindDexError, CheckpointError, ConfigError, exit_on_user_error

FORMAT = "blinddex-deploy/1"


class DependencyError(BlindDexError):
    """An optional dependency is missing."""


def _layers(mlp: nn.Module) -> list[nn.Module]:
    """The Linear and activation modules of a TorchRL MLP, in order (fp32 copies)."""
    out = [copy.deepcopy(m).float() for m in mlp.modules() if isinstance(m, (nn.Linear, nn.ELU))]
    if not out or not isinstance(out[0], nn.Linear) or not isinstance(out[-1], nn.Linear):
        raise CheckpointError("unexpected network structure: an MLP of Linear and ELU layers was expected")
    return out


class NormalizedMLP(nn.Module):
    """mlp((x - mean) / (std + eps)), and with an output normalizer its de-standardization out * (std + eps) +
    mean: the training computation in the same order (a plain fp32 MLP; the ONNX graph holds the statistics as
    constants). Folding them into the weights instead changes the rounding by ~1e-6 relative, which exceeds the
    1e-5 round-trip bound on large outputs."""

    def __init__(self, norm, mlp: nn.Module, out_norm=None):
        super().__init__()
        self.net = nn.Sequential(*_layers(mlp)).eval()
        self.register_buffer("mean", norm.mean.detach().float().clone())
        self.register_buffer("denom", (norm.std + norm.eps).detach().float().clone())
        self.out = out_norm is not None
        if self.out:
            self.register_buffer("out_mean", out_norm.mean.detach().float().clone())
            self.register_buffer("out_denom", (out_norm.std + out_norm.eps).detach().float().clone())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.net((x - self.mean) / self.denom)
        return y * self.out_denom + self.out_mean if self.out else y


def _actor_mlp(nets) -> nn.Module:
    """The actor's mean network (the MLP after its normalizer)."""
    mlps = [m for m in nets.actor.modules() if type(m).__name__ in ("AutocastMLP", "MLP")]
    if not mlps:
        raise CheckpointError("the checkpoint's actor has no MLP")
    return mlps[0]


def _definition(fn) -> str:
    doc = inspect.getdoc(fn) or ""
    return " ".join(doc.split())


def deploy_metadata(cfg: Mapping[str, Any], env, ckpt, estimator) -> dict[str, Any]:
    """The deploy.yaml content for a run's config, a one-environment env of it and its checkpoint."""
    r, task, variant = env.robot, env.task, cfg["variant"]
    policy_buf = env.buffers["policy"]
    group = policy_buf.group
    frame, start = [], 0
    for name in group.terms:
        size = env._frame((name,))[name].shape[-1]
        frame.append({"term": name, "size": int(size), "start": start, "definition": _definition(task.obs_terms[name])})
        start += size
    nu = r.nu
    meta: dict[str, Any] = {
        "format": FORMAT,
        "task": cfg["task"]["name"],
        "variant": variant["name"],
        "iteration": int(ckpt.iteration),
        "git_commit": "unknown",
        "robot": {
            "joint_names": list(r.joint_names),
            "kp": [float(v) for v in r.kp],
            "kd": [float(v) for v in r.kd],
            "effort_limit": [float(v) for v in r.effort],
            "default_pose": [float(v) for v in r.q_default],
            "action_scale": float(env.action_scale),
            "control_dt": float(env.dt),
            "physics_dt": float(env.model.opt.timestep),
            "decimation": int(env.decimation),
            "base_joint": "floating_base_joint (free joint of the pelvis; IMU frame = pelvis)",
        },
        "control": {
            "position_target": "q_des = default_pose + action_scale * actions[0:29] (actions not clipped)",
            "torque": ("alpha * (kp * (q_des - q) - kd * qd), clamped to +-effort_limit, every physics step; "
                       "q_des and alpha held for the control step"),
            "variable_stiffness": bool(env.variable_stiffness),
            "alpha": ("sigmoid(actions[29:58]) per joint" if env.variable_stiffness else "1"),
        },
        "observation": {
            "dim": int(policy_buf.dim),
            "history": int(group.history),
            "history_order": "oldest first: [frame(t-K+1), ..., frame(t)], then z_hat(t-1) for +SE",
            "history_reset": "at an episode's start every history entry is that first frame",
            "frame_dim": int(policy_buf.frame_dim),
            "frame": frame,
            "last_action": ("the full action vector (all outputs, +VS logits included) applied in the previous "
                            "control step; zeros at an episode's start"),
            "frame_time": "each frame is read after the control step's physics (the state the next action sees)",
            "noise": "none at deployment (training added uniform noise of these half-widths): "
                     + json.dumps({k: v for k, v in env.noise.items() if k in group.terms}),
        },
        "policy": {"file": "policy.onnx", "input": "obs", "output": "actions", "action_dim": int(env.action_dim),
                   "deterministic": "the Gaussian's mean (the learned std is not exported)"},
        "se_feedback": None,
    }
    if estimator is not None:
        units = task.estimator_units
        targets = [{"term": k, "size": int(sl.stop - sl.start), "start": int(sl.start),
                    "unit_scale_for_reports": float(units.get(k, (k, 1.0))[1]),
                    "definition": _definition(task.obs_terms[k])} for k, sl in env.estimator_target_layout.items()]
        meta["estimator"] = {"file": "estimator.onnx", "input": "obs (the same vector as the policy's)",
                             "output": "estimate", "dim": int(env.se_dim), "targets": targets}
    if env.se_feedback:
        sl = policy_buf.layout["se_estimate"]
        meta["se_feedback"] = {
            "start": int(sl.start), "size": int(sl.stop - sl.start),
            "source": "estimator.onnx's output at the previous control step (z_hat(t-1)), from the same obs",
            "initial": [float(v) for v in estimator.target_norm.mean],
        }
    return meta


def export_run(run_dir: Path, checkpoint: Path | None = None, out: Path | None = None) -> dict[str, Path]:
    """Write policy.onnx, estimator.onnx (where the run has an estimator) and deploy.yaml; returns their paths."""
    try:
        import onnx  # noqa: F401
    except ImportError:
        raise DependencyError("export needs onnx: pip install -e \".[onnx]\" (onnx, onnxscript, onnxruntime)") from None
    from blinddex.checkpoint import Checkpoint
    from blinddex.envs import make_env
    from blinddex.runs import atomic_write_bytes, read_run_config

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError(f"run={run_dir}: no such run directory")
    cfg = read_run_config(run_dir)
    ckpt_path = Path(checkpoint) if checkpoint else run_dir / "checkpoint.pt"
    if not ckpt_path.is_file():
        raise CheckpointError(f"{ckpt_path}: no checkpoint to export (train the run first, or pass checkpoint=)")
    ckpt = Checkpoint.load(ckpt_path)
    ckpt.check_run(cfg["task"]["name"], cfg["variant"]["name"], ckpt_path)
    out_dir = Path(out) if out else run_dir / "export"
    env = make_env(cfg, num_envs=1, seed=0, nthread=1, backend="batch")
    try:
        nets = ckpt.networks(cfg["algo"])
        estimator = ckpt.estimator(cfg["estimator"]) if ckpt.estimator_state else None
        policy = NormalizedMLP(nets.actor_norm, _actor_mlp(nets)).eval()
        modules = {"policy": (policy, "actions")}
        if estimator is not None:
            modules["estimator"] = (NormalizedMLP(estimator.input_norm, estimator.net, estimator.target_norm).eval(),
                                    "estimate")
        meta = deploy_metadata(cfg, env, ckpt, estimator)
        git = run_dir / "git.txt"
        meta["git_commit"] = git.read_text().split()[0] if git.is_file() and git.read_text().split() else "unknown"
    finally:
        env.close()
    dim = int(ckpt.dims["policy"])
    files = {}  # everything is built before anything is written: a failure leaves the old export whole
    for name, (module, output) in modules.items():
        model = _to_onnx(module, dim, output)
        model.metadata_props.add(key="blinddex_deploy", value=json.dumps(meta))
        files[name] = (out_dir / f"{name}.onnx", model.SerializeToString())
    files["deploy"] = (out_dir / "deploy.yaml",
                       yaml.safe_dump(meta, sort_keys=False, width=120, default_flow_style=None).encode())
    out_dir.mkdir(parents=True, exist_ok=True)
    for path, data in files.values():
        atomic_write_bytes(path, data)
    return {name: path for name, (path, _) in files.items()}


def _to_onnx(module: nn.Module, dim: int, output: str):
    """The module as an ONNX ModelProto with a dynamic batch axis (TorchScript-based exporter, opset 17)."""
    import io

    import onnx

    import warnings

    buf = io.BytesIO()
    example = torch.zeros(1, dim)
    with warnings.catch_warnings():  # the TorchScript exporter is deprecated (it needs no onnxscript); fine here
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(module, (example,), buf, input_names=["obs"], output_names=[output], opset_version=17,
                          dynamic_axes={"obs": {0: "batch"}, output: {0: "batch"}}, dynamo=False)
    return onnx.load_from_string(buf.getvalue())


def parse_kv(argv: list[str], allowed: Mapping[str, Any], usage: str) -> dict[str, Any]:
    """`key=value` arguments (the style of evaluate), each key known; `--help` prints the usage."""
    if any(a in ("-h", "--help") for a in argv):
        print(usage)
        raise SystemExit(0)
    out = dict(allowed)
    for a in argv:
        key, sep, value = a.partition("=")
        if not sep or key not in allowed:
            raise ConfigError(f"unknown argument {a!r}; expected key=value with key one of {', '.join(allowed)}")
        out[key] = value
    if out.get("run") is None:
        raise ConfigError("run=<run directory> is required")
    return out


USAGE = __doc__.split("\n\n")[1]


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    args = parse_kv(sys.argv[1:] if argv is None else argv, {"run": None, "checkpoint": None, "out": None},
                    "usage: python -m blinddex.export run=<run dir> [checkpoint=<file>] [out=<dir>]\n\n" + __doc__)
    paths = export_run(Path(args["run"]), args["checkpoint"] and Path(args["checkpoint"]),
                       args["out"] and Path(args["out"]))
    for name, path in paths.items():
        print(f"{name}: {path}")


if __name__ == "__main__":
    main()
