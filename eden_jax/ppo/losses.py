"""GAE and the clipped PPO loss. Arrays are time-major: [T, B, ...] (T steps, B envs).

GAE bootstraps on truncation and not on termination: every transition carries
the value of the observation it reached *before* any auto-reset
(`next_values[t] = V(info['terminal_obs'][t])`, which is V(obs[t + 1]) when the
episode goes on), so

    delta_t = r_t + gamma (1 - terminated_t) next_values_t - values_t,
    A_t     = delta_t + gamma lambda (1 - done_t) A_{t+1},

with terminated = done and not truncated. The advantage never crosses an
episode boundary; a truncated step still bootstraps from where it got to.
(brax's `ppo.losses.compute_gae` instead zeroes the delta of a truncated step,
dropping it from the advantage, because brax keeps no pre-reset observation;
hence this function.)
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def compute_gae(rewards, values, next_values, dones, truncations, gamma: float, lam: float):
  """Advantages and value targets, each [T, B].

  Args:
    rewards, values, next_values, dones, truncations: [T, B]; dones and
      truncations are 0/1 floats, truncations implying dones.
    gamma: discount; lam: GAE lambda.
  """
  terminated = dones * (1.0 - truncations)
  deltas = rewards + gamma * (1.0 - terminated) * next_values - values

  def back(acc, x):
    delta, done = x
    acc = delta + gamma * lam * (1.0 - done) * acc
    return acc, acc

  _, adv = jax.lax.scan(back, jnp.zeros_like(values[0]), (deltas, dones), reverse=True)
  return adv, adv + values


def ppo_loss(params, apply_fn, dist, batch: dict, key, *, clip_eps: float, vf_coef: float, ent_coef: float,
             normalize_advantage: bool = True):
  """SB3's PPO loss on one minibatch; returns (loss, metrics).

  loss = -mean(min(rho A, clip(rho, 1 - eps, 1 + eps) A)) + vf_coef mean((R - V)^2) - ent_coef mean(H),
  rho = exp(log pi(u) - log pi_old(u)) on the pre-tanh actions u.

  Args:
    batch: obs (normalized) [M, obs], raw_action [M, A], log_prob [M] (behaviour
      policy), advantage [M], target [M] (value target).
  """
  logits, value = apply_fn(params, batch["obs"])
  log_prob = dist.log_prob(logits, batch["raw_action"])
  log_ratio = log_prob - batch["log_prob"]
  ratio = jnp.exp(log_ratio)
  adv = batch["advantage"]
  if normalize_advantage:
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
  pg = -jnp.mean(jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - clip_eps, 1 + clip_eps) * adv))
  v_loss = jnp.mean((batch["target"] - value) ** 2)
  entropy = jnp.mean(dist.entropy(logits, key))
  loss = pg + vf_coef * v_loss - ent_coef * entropy
  metrics = {
      "loss/total": loss,
      "loss/policy": pg,
      "loss/value": v_loss,
      "loss/entropy": entropy,
      "loss/approx_kl": jnp.mean((ratio - 1.0) - log_ratio),
      "loss/clipfrac": jnp.mean((jnp.abs(ratio - 1.0) > clip_eps).astype(jnp.float32)),
  }
  return loss, metrics


def explained_variance(values, targets):
  """1 - Var(targets - values) / Var(targets); nan-free (0 where Var(targets) = 0)."""
  var = jnp.var(targets)
  return jnp.where(var > 0, 1.0 - jnp.var(targets - values) / jnp.where(var > 0, var, 1.0), 0.0)
