"""The recurrent (Gazebo-tier) policy: its network, its carry, and PPO over whole sequences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from eden_jax.networks.grid_encoder import count_params
from eden_jax.networks.recurrent import RecurrentActorCritic, initial_carry, step


def test_parameter_count_by_hand():
  obs, act = 40, 2
  net = RecurrentActorCritic(act)
  params = net.init(jax.random.PRNGKey(0), initial_carry(1), jnp.zeros((1, 1, obs)), jnp.zeros((1, 1)))
  dense = lambda i, o: i * o + o
  tower = lambda out: (dense(obs, 256) + dense(256, 256) + dense(256, 128) + 4 * (128 * 128 + 128 * 128 + 128)
                       + dense(128, 128) + dense(128, 64) + dense(64, out))
  assert count_params(params) == tower(2 * act) + tower(1)  # separate actor and critic towers


def test_carry_reset_on_episode_start_equals_a_fresh_carry():
  net = RecurrentActorCritic(2)
  T, B = 8, 3
  x = jax.random.normal(jax.random.PRNGKey(1), (T, B, 10))
  start = jnp.zeros((T, B)).at[0].set(1.0).at[5, 2].set(1.0)
  carry = jax.tree.map(lambda z: z + 0.5, initial_carry(B))  # a carry left over from an earlier episode
  params = net.init(jax.random.PRNGKey(2), carry, x, start)
  _, logits, value = net.apply(params, carry, x, start)
  _, fl, fv = net.apply(params, initial_carry(1), x[5:, 2:3], jnp.zeros((T - 5, 1)))
  np.testing.assert_allclose(np.asarray(logits[5:, 2:3]), np.asarray(fl), atol=1e-6)
  np.testing.assert_allclose(np.asarray(value[5:, 2:3]), np.asarray(fv), atol=1e-6)
  # Without the reset the carry would matter (the test can fail).
  _, nl, _ = net.apply(params, carry, x, start.at[5, 2].set(0.0))
  assert not np.allclose(np.asarray(nl[5, 2]), np.asarray(fl[0, 0]))
  # Stepping one time step at a time gives the unroll's outputs.
  c, outs = carry, []
  for t in range(T):
    c, lg, v = step(net, params, c, x[t], start[t])
    outs.append(lg)
  np.testing.assert_allclose(np.stack([np.asarray(o) for o in outs]), np.asarray(logits), atol=1e-5)
