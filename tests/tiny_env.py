"""A tiny MuJoCo task for the learning test: a 1-D point mass driven to a random target on a slider."""

from __future__ import annotations

import mujoco
import mujoco.batch
import torch
from tensordict import TensorDict
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

XML = """
<mujoco>
  <option timestep="0.02"/>
  <worldbody>
    <body name="mass">
      <joint name="slide" type="slide" axis="1 0 0" damping="0.5"/>
      <geom type="sphere" size="0.05" mass="1"/>
    </body>
  </worldbody>
  <actuator><motor joint="slide" gear="1" ctrlrange="-5 5" ctrllimited="true"/></actuator>
</mujoco>
"""


class PointMassEnv(EnvBase):
    """Keys as the G1 env's: `policy` (x - target, v), `critic` (same), reward -(x - target)^2."""

    batch_locked = True

    def __init__(self, num_envs: int = 64, episode_steps: int = 50, seed: int = 0):
        super().__init__(batch_size=torch.Size([num_envs]))
        self.model = mujoco.MjModel.from_xml_string(XML)
        self.sim = mujoco.batch.Batch(self.model, num_envs, 1)
        self.qpos = torch.from_numpy(self.sim.bind("qpos"))
        self.qvel = torch.from_numpy(self.sim.bind("qvel"))
        self.ctrl = torch.from_numpy(self.sim.bind("ctrl"))
        self.n, self.episode_steps = num_envs, episode_steps
        self.target = torch.zeros(num_envs)
        self.t = torch.zeros(num_envs, dtype=torch.long)
        self.g = torch.Generator().manual_seed(seed)
        n = num_envs
        self.observation_spec = Composite(policy=Unbounded((n, 2)), critic=Unbounded((n, 2)), shape=(n,))
        self.action_spec = Unbounded((n, 1))
        self.reward_spec = Unbounded((n, 1))
        self.done_spec = Composite(
            done=Categorical(2, (n, 1), dtype=torch.bool),
            terminated=Categorical(2, (n, 1), dtype=torch.bool),
            truncated=Categorical(2, (n, 1), dtype=torch.bool),
            shape=(n,),
        )

    def _obs(self):
        o = torch.stack([self.qpos[:, 0].float() - self.target, self.qvel[:, 0].float()], -1)
        return {"policy": o, "critic": o.clone()}

    def _reset(self, td=None, **kw):
        mask = td["_reset"].reshape(-1) if td is not None and "_reset" in td.keys() else torch.ones(self.n, dtype=torch.bool)
        ids = mask.nonzero().squeeze(-1)
        self.sim.reset(ids.numpy())
        self.target[ids] = 2.0 * torch.rand(len(ids), generator=self.g) - 1.0
        self.t[ids] = 0
        f = torch.zeros(self.n, 1, dtype=torch.bool)
        return TensorDict({**self._obs(), "done": f, "terminated": f.clone(), "truncated": f.clone()}, self.batch_size)

    def _step(self, td):
        self.ctrl[:, 0] = td["action"][:, 0].double().clamp(-5, 5)
        self.sim.step(None, nstep=1)
        self.t += 1
        err = self.qpos[:, 0].float() - self.target
        reward = -(err**2)
        trunc = (self.t >= self.episode_steps)[:, None]
        f = torch.zeros(self.n, 1, dtype=torch.bool)
        return TensorDict({**self._obs(), "reward": reward[:, None], "done": trunc, "terminated": f, "truncated": trunc},
                          self.batch_size)

    def _set_seed(self, seed):
        if seed is not None:
            self.g.manual_seed(seed)
