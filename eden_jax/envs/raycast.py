"""Ray casting against a model made only of boxes: the slab test, exact, cheaper than `mjx.ray`.

Every geom a sensor ray can hit in our scenes (walls, objects, the goal box) is a
box. `mjx.ray` intersects a box by solving for each of its six faces and checking
the hit point against the face's extent (gathers included); the slab test gives
the same distance from three divisions per box: in the box's frame, with the ray
p + t d, the ray is inside slab i for t between (-h_i - p_i) / d_i and
(h_i - p_i) / d_i; it enters the box at the largest entry t and leaves at the
smallest exit t, and hits it where entry <= exit and exit >= 0. From inside a box
(entry < 0) the hit is the exit face, as `mjx.ray` reports it.

`BoxCaster.from_model` returns None for a model with any other geom type: the
caller then falls back to `mjx.ray` (`eden_jax.envs.sensors`).
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import mujoco
import numpy as np


@dataclasses.dataclass(frozen=True)
class BoxCaster:
  """Boxes as (G, 3) centres, (G, 3, 3) rotations (columns: the box's axes in the world), (G, 3) half sizes,
  and (G,) geom groups; all fixed (static geoms)."""

  centres: np.ndarray
  rotations: np.ndarray
  half: np.ndarray
  groups: np.ndarray

  @classmethod
  def from_model(cls, model: mujoco.MjModel, data: mujoco.MjData) -> BoxCaster | None:
    """The caster for `model`'s geoms at `data`'s kinematics (mj_kinematics run), or None when a geom is not a
    box."""
    if model.ngeom == 0 or np.any(model.geom_type != mujoco.mjtGeom.mjGEOM_BOX):
      return None
    return cls(np.asarray(data.geom_xpos, np.float32), np.asarray(data.geom_xmat, np.float32).reshape(-1, 3, 3),
               np.asarray(model.geom_size, np.float32), np.asarray(model.geom_group, np.int32))

  def distance(self, origin: jnp.ndarray, directions: jnp.ndarray, groups: tuple[int, ...]) -> jnp.ndarray:
    """(N,) distance along each unit direction (N, 3) from `origin` (3,) to the nearest box of the geom groups
    `groups` (a 0/1 flag per group, `mjx.ray`'s `geomgroup`); inf where none is hit."""
    keep = np.asarray(groups, bool)[self.groups]
    c, rot, h = self.centres[keep], self.rotations[keep], self.half[keep]
    if c.shape[0] == 0:
      return jnp.full(directions.shape[:1], jnp.inf, jnp.float32)
    h = jnp.asarray(h)
    if np.allclose(rot, np.eye(3)):  # axis-aligned (every shipped scene): the world frame is each box's frame
      p = origin[None] - jnp.asarray(c)  # [G, 3]
      d = jnp.broadcast_to(directions[:, None], (directions.shape[0], c.shape[0], 3))  # [N, G, 3]
    else:  # into each box's frame: p = R^T (origin - c), d = R^T direction
      p = jnp.einsum("gji,gj->gi", jnp.asarray(rot), origin[None] - jnp.asarray(c))
      d = jnp.einsum("gji,nj->ngi", jnp.asarray(rot), directions)
    return jnp.min(slab_distance(p, d, h, d == 0.0), axis=-1)


def slab_distance(p: jnp.ndarray, d: jnp.ndarray, h: jnp.ndarray, parallel: jnp.ndarray) -> jnp.ndarray:
  """The slab test of the ray p + t d (t >= 0) against the box |x_i| <= h_i, in the box's frame, any number of
  axes (the last one; broadcasting over the others): the distance along `d` to where the ray first meets the box,
  its exit when it starts inside, inf when it misses. `parallel`: where a component of `d` counts as 0 (the ray
  parallel to that slab: inside it for every t, or never)."""
  inv = 1.0 / jnp.where(parallel, 1.0, d)
  t1, t2 = (-h - p) * inv, (h - p) * inv
  inside = jnp.abs(p) <= h
  t_in = jnp.where(parallel, jnp.where(inside, -jnp.inf, jnp.inf), jnp.minimum(t1, t2)).max(-1)
  t_out = jnp.where(parallel, jnp.where(inside, jnp.inf, -jnp.inf), jnp.maximum(t1, t2)).min(-1)
  hit = (t_in <= t_out) & (t_out >= 0.0)
  return jnp.where(hit, jnp.where(t_in >= 0.0, t_in, t_out), jnp.inf)
