"""Physics backends of `BlindDexEnv`: N simulations of one model behind one small interface.

`env.backend: batch` -- `mujoco.batch.Batch`, MuJoCo's C engine on a native thread pool (float64). The default.
`env.backend: warp`  -- MuJoCo Warp (`mujoco_warp`, float32), on a CUDA device or Warp's CPU device.

Both give the environment the same things: live (N, ...) float64 torch tensors of the state it reads and writes
(`view`), per-simulation model fields (`expand`), and `step` / `reset` / `forward` / `set_const` over all rows or
a subset, with the semantics of `mujoco.batch`:

- `step(nstep)` runs `nstep` physics steps, then the position and velocity stages at the new state (body poses are
  current; the acceleration-stage outputs -- contact sensors, actuator forces -- are those of the last substep);
  it returns the (N,) bool of the simulations that failed (MuJoCo's warnings, a contact or constraint buffer
  overflow), whose counters it clears.
- `reset(ids, keyframe)` puts rows `ids` at the keyframe (no forward); `forward(ids)` and `set_const(ids)`
  recompute rows `ids` only: every other row keeps its outputs (sensors, forces) from the last step.

The warp backend keeps float64 host tensors (the environment's tensors are host tensors) and copies the state to
the device before each call and the outputs back after it; on Warp's CPU device those copies are cheap memcpys.
"""

from __future__ import annotations

import copy
import logging
from typing import Any, Mapping

import mujoco
import mujoco.batch
import numpy as np
import torch
import warnings

from blinddex.errors import ConfigError

log = logging.getLogger(__name__)

BACKENDS = ("batch", "warp")
_STAGE_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)

# data fields the environment binds: read-write state, and outputs it only reads
STATE_FIELDS = ("qpos", "qvel", "ctrl", "mocap_pos", "xfrc_applied")
OUTPUT_FIELDS = ("sensordata", "actuator_force", "xpos", "xquat")


def _torch_view(array: np.ndarray) -> torch.Tensor:
    """Zero-copy torch view of a Batch array (read-only output arrays are only ever read)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="The given NumPy array is not writable")
        return torch.from_numpy(array)


class BatchBackend:
    """`mujoco.batch.Batch`: views are the batch's own memory (zero copy)."""

    name = "batch"

    def __init__(self, model: mujoco.MjModel, num_envs: int, nthread: int = 0):
        self.model, self.num_envs = model, num_envs
        self.batch = mujoco.batch.Batch(model, num_envs, nthread)
        self._warning = self.batch.warning  # live (N, mjNWARNING, 2) int32: [last info, count] per warning

    def view(self, field: str) -> torch.Tensor:
        """Live (N, ...) float64 view of a data field (`qpos`, `sensordata`, ...)."""
        return _torch_view(self.batch.bind(field))

    def expand(self, field: str) -> torch.Tensor:
        """Live (N, ...) per-simulation values of a model field (made per-simulation by this call)."""
        return _torch_view(self.batch.expand(field))

    def step(self, nstep: int) -> np.ndarray:
        failed = np.zeros(self.num_envs, dtype=bool)
        try:
            # mjSTAGE_VEL: body poses are computed at the new state (free: the next step starts from them)
            self.batch.step(None, nstep=nstep, stage=_STAGE_VEL)
        except mujoco.batch.SimulationError as err:  # those sims kept their state
            failed[np.asarray(err.ids, dtype=np.int64)] = True
            log.warning("MuJoCo failed in %d simulations (reset): %s", int(failed.sum()), err)
        counts = self._warning[:, :, 1]
        warned = counts.any(axis=1)
        if warned.any():
            failed |= warned
            counts[warned] = 0
        return failed

    def reset(self, ids: np.ndarray, keyframe: int) -> None:
        self.batch.reset(ids, keyframe, stage=int(mujoco.mjtStage.mjSTAGE_NONE))

    def forward(self, ids: np.ndarray | None = None) -> None:
        self.batch.forward(ids)

    def set_const(self, ids: np.ndarray) -> None:
        self.batch.set_const(ids)

    def get_model(self, i: int) -> mujoco.MjModel:
        return self.batch.get_model(i)

    def get_data(self, i: int, data: mujoco.MjData) -> None:
        self.batch.get_data(i, data)


# Model fields mj_setConst derives from others: expanding an input expands its outputs, so that set_const can
# write each simulation's own values (MuJoCo Warp writes a shared (1, ...) field from every world at once).
_SETCONST_OUTPUTS = {
    "body_mass": ("body_subtreemass", "body_invweight0", "dof_invweight0", "actuator_acc0", "cam_poscom0",
                  "light_poscom0"),
    "body_inertia": ("body_invweight0", "dof_invweight0", "actuator_acc0"),
    "geom_size": ("geom_rbound", "geom_aabb"),
}


class WarpBackend:
    """MuJoCo Warp on `device` (`cpu`, `cuda`, `cuda:1`, ...), float32 on the device, float64 host views.

    `nconmax` (contacts per world, pooled over the worlds: nconmax x N in all) and `njmax` (constraint rows per
    world) size the contact and constraint buffers; None takes MuJoCo Warp's defaults. A world whose constraint
    rows overflow fails (the analogue of MuJoCo's full-buffer warning) and is reset by the environment. The
    contact pool is shared: when it overflows, MuJoCo Warp cannot say whose contacts were dropped and flags
    every world, so every world fails (logged as an error: raise `env.warp.nconmax`).
    """

    name = "warp"

    def __init__(self, model: mujoco.MjModel, num_envs: int, device: str = "cpu", nconmax: int | None = 64,
                 njmax: int | None = 320):
        try:
            import warp as wp

            wp.config.quiet = True  # no start-up banner
            import mujoco_warp as mjw
        except ImportError as err:
            raise ConfigError(f"env.backend=warp needs MuJoCo Warp ({err}); install it with "
                              "pip install -e '.[warp]'") from None
        self.mjw, self.wp = mjw, wp
        self.model, self.num_envs = model, num_envs
        self.device = wp.get_device(device)
        with wp.ScopedDevice(self.device):
            try:
                self.m = mjw.put_model(model)
            except NotImplementedError as err:  # an actuator, sensor, geom or option MuJoCo Warp lacks
                raise ConfigError(f"env.backend=warp: this model uses a feature MuJoCo Warp does not support: {err}; "
                                  "use env.backend=batch") from None
            self.d = mjw.make_data(model, nworld=num_envs, nconmax=nconmax, njmax=njmax)
        # a full buffer fails (below), as MuJoCo's full-buffer warnings do in C; an unconverged solve does not
        # (the C engine does not warn about its iteration limits either); MuJoCo Warp's own per-kernel prints are
        # replaced by one logged line per step
        ot = mjw.OverflowType
        self._failing = int(ot.ALL) & ~int(ot.ITERATIONS) & ~int(ot.LS_ITERATIONS)
        self._pooled = int(ot.BROADPHASE) | int(ot.NARROWPHASE)  # the contact pool: every world is flagged
        self.m.opt.warn_overflow = 0
        self.nconmax, self.njmax = nconmax, njmax
        self._host: dict[str, torch.Tensor] = {}  # float64 host copies, by data field
        self._model_host: dict[str, torch.Tensor] = {}  # per-simulation model fields
        for f in (*STATE_FIELDS, *OUTPUT_FIELDS):
            if f == "mocap_pos" and model.nmocap == 0:
                continue
            self._host[f] = self._dev(getattr(self.d, f)).to("cpu", torch.float64).clone()
        log.info("physics: MuJoCo Warp %s on %s, %d worlds. Differences from the C engine: float32; fixed buffers "
                 "(nconmax %s contacts, njmax %s constraint rows per world; a world whose rows overflow fails and "
                 "is reset, a contact-pool overflow fails every world); no MuJoCo warnings (a diverging world is caught by the finite / max_qvel check); an "
                 "unconverged solve is not reported", mjw.__version__, self.device, num_envs, nconmax, njmax)

    # ------------------------------------------------------------------ warp <-> torch
    def _dev(self, array) -> torch.Tensor:
        """Zero-copy torch view of a warp array (vector dtypes become a trailing dimension)."""
        return self.wp.to_torch(array)

    def _sync(self) -> None:
        """On a GPU: order torch's copies and Warp's kernels (no-op on the CPU device)."""
        if self.device.is_cuda:
            self.wp.synchronize_device(self.device)
            torch.cuda.synchronize(self.device.ordinal)

    def _push(self) -> None:
        """Host state and every per-simulation model field -> device (each call: the env may have written any,
        e.g. +VS the gains every step, randomization at resets)."""
        for f in STATE_FIELDS:
            if f in self._host:
                self._dev(getattr(self.d, f)).copy_(self._host[f])
        for f, host in self._model_host.items():
            self._dev(getattr(self.m, f)).copy_(host)
        self._sync()

    def _pull(self, fields, ids: np.ndarray | None = None) -> None:
        """Device -> host, for rows `ids` (None: all)."""
        self._sync()
        for f in fields:
            if f not in self._host:
                continue
            self._copy_rows(self._host[f], self._dev(getattr(self.d, f)), ids)

    @staticmethod
    def _copy_rows(host: torch.Tensor, dev: torch.Tensor, ids: np.ndarray | None) -> None:
        if ids is None:
            host.copy_(dev)
        else:
            rows = torch.as_tensor(ids, dtype=torch.long)
            host[rows] = dev[rows.to(dev.device)].to("cpu", torch.float64)

    # ------------------------------------------------------------------ the backend interface
    def view(self, field: str) -> torch.Tensor:
        if field not in self._host:
            raise KeyError(f"the warp backend binds {', '.join(self._host)}; not {field!r}")
        return self._host[field]

    def expand(self, field: str) -> torch.Tensor:
        if field in self._model_host:
            return self._model_host[field]
        for f in (field, *_SETCONST_OUTPUTS.get(field, ())):
            if f in self._model_host:
                continue
            shared = getattr(self.m, f)
            if shared.shape[0] != 1:
                raise ValueError(f"model field {f!r} is not a per-world field of MuJoCo Warp")
            # (1, ...) -> (N, ...): every world starts at the model's value
            per_world = self.wp.array(np.repeat(shared.numpy(), self.num_envs, axis=0), dtype=shared.dtype,
                                      device=self.device)
            setattr(self.m, f, per_world)
            self._model_host[f] = self._dev(per_world).to("cpu", torch.float64).clone()
        return self._model_host[field]

    def step(self, nstep: int) -> np.ndarray:
        self._push()
        self.d.overflow.zero_()
        with self.wp.ScopedDevice(self.device):
            for _ in range(nstep):
                self.mjw.step(self.m, self.d)
            # the position and velocity stages at the new state (mjSTAGE_VEL, as mj_step1): body poses and
            # position / velocity sensors current; acceleration-stage outputs (contact sensors, actuator forces)
            # kept from the last substep (sensor_pos / sensor_vel write only their own sensors)
            self.mjw.fwd_position(self.m, self.d)
            self.mjw.sensor_pos(self.m, self.d)
            self.mjw.fwd_velocity(self.m, self.d)
            self.mjw.sensor_vel(self.m, self.d)
        self._pull((*STATE_FIELDS, *OUTPUT_FIELDS))
        flags = self.d.overflow.numpy()
        overflow = (flags & self._failing) != 0
        if (flags & self._pooled).any():
            log.error("MuJoCo Warp: the contact pool (env.warp.nconmax %s x %d worlds) overflowed: contacts were "
                      "dropped, in which world is unknown, so all %d simulations fail (reset); raise "
                      "env.warp.nconmax", self.nconmax, self.num_envs, self.num_envs)
        elif overflow.any():
            log.warning("MuJoCo Warp: constraint rows overflowed (env.warp.njmax %s) in %d simulations (reset; "
                        "raise env.warp.njmax)", self.njmax, int(overflow.sum()))
        return overflow

    def reset(self, ids: np.ndarray, keyframe: int) -> None:
        keys = np.full(self.num_envs, -1, dtype=np.int32)
        keys[ids] = keyframe
        self._push()
        with self.wp.ScopedDevice(self.device):
            self.mjw.reset_data_keyframe(self.m, self.d, self.wp.array(keys, dtype=int))
        self._pull(STATE_FIELDS, ids)

    def forward(self, ids: np.ndarray | None = None) -> None:
        self._push()
        with self.wp.ScopedDevice(self.device):
            self.mjw.forward(self.m, self.d)
        self._pull(OUTPUT_FIELDS, ids)  # the other rows keep their last step's outputs, as mujoco.batch does

    def set_const(self, ids: np.ndarray) -> None:
        self._push()
        with self.wp.ScopedDevice(self.device):
            self.mjw.set_const(self.m, self.d)
        for f, host in self._model_host.items():  # the derived constants (the other rows' are unchanged)
            self._copy_rows(host, self._dev(getattr(self.m, f)), ids)
        self._pull(OUTPUT_FIELDS, ids)

    def get_model(self, i: int) -> mujoco.MjModel:
        """Simulation i's model (its per-simulation fields written into a copy of the compiled model)."""
        model = copy.copy(self.model)
        for f, host in self._model_host.items():
            getattr(model, f)[...] = host[i].numpy().reshape(getattr(model, f).shape)
        return model

    def get_data(self, i: int, data: mujoco.MjData) -> None:
        self._push()
        with self.wp.ScopedDevice(self.device):
            self.mjw.get_data_into(data, self.model, self.d, world_id=i)


def make_backend(name: str, model: mujoco.MjModel, num_envs: int, nthread: int = 0,
                 warp: Mapping[str, Any] | None = None):
    """The backend called `name` (`env.backend`); `warp` holds `env.warp` (device, nconmax, njmax)."""
    if name == "batch":
        return BatchBackend(model, num_envs, nthread)
    if name == "warp":
        w = dict(warp or {})
        return WarpBackend(model, num_envs, device=str(w.get("device", "cpu")), nconmax=w.get("nconmax", 64),
                           njmax=w.get("njmax", 320))
    raise ConfigError(f"unknown env.backend {name!r}; valid: {', '.join(BACKENDS)}")
