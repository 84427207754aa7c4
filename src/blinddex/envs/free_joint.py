"""`FreeJoint`: read and write access to one free joint's rows of the batch state (a robot's base, an object)."""

from __future__ import annotations

import torch


class FreeJoint:
    """Read and write access to one free joint's rows of the batch state (the robot's base, an object).

    `ids` selects rows (None: all); positions are world (m), `quat` (w, x, y, z); `lin` is the world linear
    velocity and `ang` the angular velocity in the body frame (MuJoCo's free-joint convention).
    """

    def __init__(self, qpos: torch.Tensor, qvel: torch.Tensor, qpos_adr: int, qvel_adr: int):
        self._qpos, self._qvel = qpos, qvel
        self.qpos_adr, self.qvel_adr = qpos_adr, qvel_adr

    @staticmethod
    def _rows(ids):
        return slice(None) if ids is None else ids

    def qpos(self) -> torch.Tensor:
        """(N, 7) position and orientation (float64 copy)."""
        return self._qpos[:, self.qpos_adr : self.qpos_adr + 7].clone()

    def qvel(self) -> torch.Tensor:
        """(N, 6) linear (world) and angular (body) velocity (float64 copy)."""
        return self._qvel[:, self.qvel_adr : self.qvel_adr + 6].clone()

    def set_pose(self, ids=None, pos=None, quat=None) -> None:
        a, r = self.qpos_adr, self._rows(ids)
        if pos is not None:
            self._qpos[r, a : a + 3] = torch.as_tensor(pos).double()
        if quat is not None:
            self._qpos[r, a + 3 : a + 7] = torch.as_tensor(quat).double()

    def translate(self, ids=None, delta=None) -> None:
        """Move by `delta` (world, (k, 2) horizontal or (k, 3))."""
        delta = torch.as_tensor(delta).double()
        a, r = self.qpos_adr, self._rows(ids)
        self._qpos[r, a : a + delta.shape[-1]] += delta

    def set_velocity(self, ids=None, lin=None, ang=None) -> None:
        v, r = self.qvel_adr, self._rows(ids)
        if lin is not None:
            self._qvel[r, v : v + 3] = torch.as_tensor(lin).double()
        if ang is not None:
            self._qvel[r, v + 3 : v + 6] = torch.as_tensor(ang).double()

    def add_velocity(self, ids=None, lin=None, ang=None, lin_xy=None) -> None:
        """Add to the velocity: `lin` (3), `lin_xy` (its horizontal part only), `ang` (3)."""
        v, r = self.qvel_adr, self._rows(ids)
        if lin is not None:
            self._qvel[r, v : v + 3] += torch.as_tensor(lin).double()
        if lin_xy is not None:
            self._qvel[r, v : v + 2] += torch.as_tensor(lin_xy).double()
        if ang is not None:
            self._qvel[r, v + 3 : v + 6] += torch.as_tensor(ang).double()
