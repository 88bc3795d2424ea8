"""Small MuJoCo accessors shared by the scenario models."""

from __future__ import annotations

import mujoco
import numpy as np


def site_xyz_yaw(data: mujoco.MjData, site: int) -> np.ndarray:
    """[x, y, z, yaw] of a site: Schoenflies-motion external coordinates (m, rad)."""
    pos = data.site_xpos[site]
    xmat = data.site_xmat[site]
    return np.array([pos[0], pos[1], pos[2], np.arctan2(xmat[3], xmat[0])])


def site_jacobian_xyz_yaw(model: mujoco.MjModel, data: mujoco.MjData, site: int) -> np.ndarray:
    """d[x, y, z, yaw]/dq over all dofs (4 x nv), from ``mj_jacSite``."""
    jp = np.zeros((3, model.nv))
    jr = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jp, jr, site)
    return np.vstack([jp, jr[2:3]])


def physics_clock(n: int, dt: float) -> np.ndarray:
    """MuJoCo's ``data.time`` after 0, 1, ..., n steps of ``dt`` from 0: it adds ``dt`` at each step,
    so entry j is the sequential sum of j steps (``np.add.accumulate``), not ``j * dt``. A batched env
    whose envs share one model sets each env's own clock from it."""
    return np.concatenate([[0.0], np.add.accumulate(np.full(int(n), float(dt)))])
