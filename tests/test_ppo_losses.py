"""GAE against a Python loop; the PPO loss against a hand computation; SPL and normalized steps."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.training import distribution

from eden_jax import evaluate
from eden_jax.ppo.losses import compute_gae, explained_variance, ppo_loss
from eden_jax.scenes.shortest_path import shortest_path_length


def gae_reference(r, v, v_next, done, trunc, gamma, lam):
  """Textbook GAE, one env at a time, with truncation bootstrapping from the pre-reset value."""
  T, B = r.shape
  adv = np.zeros((T, B))
  for b in range(B):
    a = 0.0
    for t in reversed(range(T)):
      terminal = done[t, b] and not trunc[t, b]
      nxt = 0.0 if terminal else v_next[t, b]
      delta = r[t, b] + gamma * nxt - v[t, b]
      a = delta + (0.0 if done[t, b] else gamma * lam * a)
      adv[t, b] = a
  return adv, adv + v


def test_gae_matches_python_loop_with_terminations_and_truncations():
  rng = np.random.default_rng(0)
  T, B = 37, 5
  r, v, vn = rng.normal(size=(3, T, B))
  done = rng.random((T, B)) < 0.15
  trunc = done & (rng.random((T, B)) < 0.5)
  assert trunc.any() and (done & ~trunc).any()
  adv, ret = compute_gae(*(jnp.asarray(x, jnp.float32) for x in (r, v, vn, done, trunc)), 0.99, 0.95)
  eadv, eret = gae_reference(r, v, vn, done, trunc, 0.99, 0.95)
  np.testing.assert_allclose(np.asarray(adv), eadv, atol=1e-5)
  np.testing.assert_allclose(np.asarray(ret), eret, atol=1e-5)


def test_gae_truncation_bootstraps_but_termination_does_not():
  one = lambda x: jnp.asarray([[x]], jnp.float32)
  # r = 1, V(s) = 0, V(s') = 10: terminated -> A = 1; truncated -> A = 1 + gamma * 10.
  a_term, _ = compute_gae(one(1), one(0), one(10), one(1), one(0), 0.9, 0.95)
  a_trunc, _ = compute_gae(one(1), one(0), one(10), one(1), one(1), 0.9, 0.95)
  assert float(a_term[0, 0]) == pytest.approx(1.0)
  assert float(a_trunc[0, 0]) == pytest.approx(1.0 + 0.9 * 10)


def test_ppo_loss_against_hand_computation():
  dist = distribution.NormalTanhDistribution(event_size=2)
  rng = np.random.default_rng(1)
  M = 6
  logits = rng.normal(size=(M, 4)).astype(np.float32)
  value = rng.normal(size=M).astype(np.float32)
  raw = rng.normal(size=(M, 2)).astype(np.float32)
  old_logp = rng.normal(size=M).astype(np.float32) - 3.0
  adv = rng.normal(size=M).astype(np.float32)
  target = rng.normal(size=M).astype(np.float32)
  batch = {"obs": jnp.zeros((M, 1)), "raw_action": raw, "log_prob": old_logp, "advantage": adv, "target": target}
  apply_fn = lambda params, obs: (params["logits"], params["value"])
  params = {"logits": jnp.asarray(logits), "value": jnp.asarray(value)}
  loss, m = ppo_loss(params, apply_fn, dist, batch, jax.random.PRNGKey(0), clip_eps=0.2, vf_coef=0.5,
                     ent_coef=0.0)

  # By hand: tanh-squashed Gaussian log-density of the pre-tanh action u.
  loc, s = logits[:, :2].astype(np.float64), logits[:, 2:].astype(np.float64)
  sigma = np.log1p(np.exp(s)) + 0.001
  u = raw.astype(np.float64)
  logp = np.sum(-0.5 * ((u - loc) / sigma) ** 2 - np.log(sigma) - 0.5 * math.log(2 * math.pi)
                - np.log(1 - np.tanh(u) ** 2), axis=1)
  ratio = np.exp(logp - old_logp)
  a = (adv - adv.mean()) / (adv.std() + 1e-8)
  pg = -np.mean(np.minimum(ratio * a, np.clip(ratio, 0.8, 1.2) * a))
  vl = np.mean((target - value) ** 2)
  assert float(m["loss/policy"]) == pytest.approx(pg, rel=1e-4, abs=1e-5)
  assert float(m["loss/value"]) == pytest.approx(vl, rel=1e-5)
  assert float(loss) == pytest.approx(pg + 0.5 * vl, rel=1e-4, abs=1e-5)
  assert float(m["loss/clipfrac"]) == pytest.approx(np.mean(np.abs(ratio - 1) > 0.2))
  assert float(m["loss/approx_kl"]) == pytest.approx(np.mean(ratio - 1 - np.log(ratio)), rel=1e-4, abs=1e-5)
  # The entropy bonus enters with the opposite sign of its coefficient.
  loss_e, m_e = ppo_loss(params, apply_fn, dist, batch, jax.random.PRNGKey(0), clip_eps=0.2, vf_coef=0.5,
                         ent_coef=0.1)
  assert float(loss_e) == pytest.approx(float(loss) - 0.1 * float(m_e["loss/entropy"]), rel=1e-5)


def test_explained_variance():
  t = jnp.array([1.0, 2.0, 3.0, 4.0])
  assert float(explained_variance(t, t)) == pytest.approx(1.0)
  assert float(explained_variance(jnp.full(4, 2.5), t)) == pytest.approx(0.0)
  assert float(explained_variance(t, jnp.ones(4))) == 0.0


def test_spl_on_hand_built_episodes():
  success = np.array([1.0, 1.0, 0.0, 1.0])
  shortest = np.array([5.0, 5.0, 5.0, 4.0])
  travelled = np.array([5.0, 10.0, 3.0, 2.0])  # optimal, twice as long, failed, shorter than l (clipped)
  np.testing.assert_allclose(evaluate.spl(success, shortest, travelled), [1.0, 0.5, 0.0, 1.0])


def test_success_by_shortest_path_counts_each_band_by_hand():
  # Lengths 1, 1.5 (band 0-2), 3 (2-4), 8 (8-12: a length on an edge goes up), 20 (>= 12), inf (no band).
  shortest = np.array([1.0, 1.5, 3.0, 8.0, 20.0, np.inf])
  success = np.array([1.0, 0.0, 1.0, 1.0, 0.0, 1.0])
  bands = evaluate.success_by_shortest_path(success, shortest, edges=(0.0, 2.0, 4.0, 8.0, 12.0))
  assert [b["shortest_path_m"] for b in bands] == [[0.0, 2.0], [2.0, 4.0], [4.0, 8.0], [8.0, 12.0], [12.0, None]]
  assert [b["episodes"] for b in bands] == [2, 1, 0, 1, 1]
  assert [b["success_rate"] for b in bands] == [0.5, 1.0, None, 1.0, 0.0]
  lo, hi = bands[0]["success_rate_ci95"]
  assert lo < 0.5 < hi and bands[2]["success_rate_ci95"] == [0.0, 1.0]


def test_wilson_interval_by_hand_and_its_bounds_at_none_and_all():
  # k = 0: [0, z^2/n / (1 + z^2/n)]; k = n: its mirror. k = 5 of 10: centred on 0.5, half-width
  # z sqrt(0.025 + z^2/400) / (1 + z^2/10).
  z2 = 1.96 ** 2
  top = z2 / 5 / (1 + z2 / 5)
  assert evaluate._wilson(0, 5) == [0.0, pytest.approx(top, abs=1e-12)] and evaluate._wilson(0, 5)[0] == 0.0
  assert evaluate._wilson(5, 5) == [pytest.approx(1 - top, abs=1e-12), 1.0] and evaluate._wilson(5, 5)[1] == 1.0
  half = 1.96 * math.sqrt(0.025 + z2 / 400) / (1 + z2 / 10)
  np.testing.assert_allclose(evaluate._wilson(5, 10), [0.5 - half, 0.5 + half], atol=1e-12)
  assert all(0.0 <= b <= 1.0 for n in range(1, 60) for k in (0, n) for b in evaluate._wilson(k, n))


def test_normalized_steps_over_doors_and_in_the_open_room(scenes):
  cx = scenes["complex_room"]
  start = np.array([[1.0, 1.0]])
  # Doors (5, 7.5), (2.5, 5), (5, 2.5): |dx| + |dy| = 10.5 + 5.5 + 5.5 = 21.5.
  np.testing.assert_allclose(evaluate.normalized_steps(cx, start, np.array([43.0])), [43.0 / 21.5])
  op = scenes["open_room"]
  # No doors: start -> goal (7.5, 2.5): 6.5 + 1.5 = 8.
  np.testing.assert_allclose(evaluate.normalized_steps(op, start, np.array([40.0])), [5.0])


def test_shortest_path_lengths(scenes):
  op, cx = scenes["open_room"], scenes["complex_room"]
  starts = np.array([[1.0, 9.0], [1.0, 1.0], [9.0, 9.0], [2.0, 6.0]])
  straight = np.linalg.norm(starts - op.goal_xy, axis=1) - op.success_radius
  got = shortest_path_length(op, starts)
  assert np.all(got >= straight - 0.08) and np.all(got <= straight * 1.04 + 0.08)
  # Upper-right room: the path must go through D1, D2 and D3; the polyline through the door
  # centres is an upper bound, the straight line a (much) lower one.
  p = np.array([[9.0, 9.0]])
  doors = [np.array(d) for d in ([5.0, 7.5], [2.5, 5.0], [5.0, 2.5])]
  poly = np.linalg.norm(p[0] - doors[0]) + np.linalg.norm(doors[0] - doors[1]) + np.linalg.norm(doors[1] - doors[2])
  poly += np.linalg.norm(doors[2] - cx.goal_xy) - cx.success_radius
  got = shortest_path_length(cx, p)[0]
  assert 0.9 * poly < got <= poly * 1.04
  assert shortest_path_length(cx, np.array([[7.5, 2.5]]))[0] == 0.0
