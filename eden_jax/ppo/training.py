"""The jitted PPO training iteration and the outer scan over iterations.

One iteration (pure, one seed):

1. rollout: `lax.scan` over `rollout_length` steps of `num_envs` vmapped envs,
   sampling from the tanh-Gaussian policy on normalized observations;
2. update the observation normalizer with the rollout's observations;
3. values of every observation and of every pre-reset `terminal_obs`, GAE;
4. `epochs` passes of shuffled minibatches through the clipped PPO loss,
   optax (grad-norm clip + Adam).

`Trainer.run` scans `iterations_per_call` iterations inside one jitted call
and vmaps over seeds: the leading axis of every `TrainState` leaf is the seed.
"""

from __future__ import annotations

import dataclasses
import functools
import time

import flax.struct
import jax
import jax.numpy as jnp
import optax
from brax.training.acme import running_statistics

from eden_jax.networks import make_actor_critic
from eden_jax.ppo.config import TrainConfig
from eden_jax.ppo.losses import compute_gae, explained_variance, ppo_loss

OBS_CLIP = 10.0  # normalized observations are clipped to +-OBS_CLIP


@flax.struct.dataclass
class TrainState:
  """Everything that changes during training (one seed; stacked over seeds in `Trainer`)."""

  params: dict
  opt_state: optax.OptState
  normalizer: running_statistics.RunningStatisticsState
  env_state: object
  episode_return: jax.Array  # [num_envs] return so far of each env's current episode
  rng: jax.Array
  iteration: jax.Array  # int32: completed iterations; env steps = iteration * batch_size


@dataclasses.dataclass(frozen=True, eq=False)
class Trainer:
  """Builds the pure functions of one configuration (`env` must auto-reset)."""

  env: object
  cfg: TrainConfig

  def __post_init__(self):
    net, dist = make_actor_critic(self.env.action_size, self.cfg.hidden)
    object.__setattr__(self, "net", net)
    object.__setattr__(self, "dist", dist)
    tx = optax.chain(optax.clip_by_global_norm(self.cfg.max_grad_norm),
                     optax.adam(self.cfg.learning_rate, eps=1e-5))
    object.__setattr__(self, "tx", tx)

  # -- policy --------------------------------------------------------------------------

  def normalize(self, normalizer, obs):
    if not self.cfg.normalize_observations:
      return obs
    return running_statistics.normalize(obs, normalizer, max_abs_value=OBS_CLIP)

  def policy(self, params, normalizer, obs, key, deterministic: bool = False):
    """Actions in [-1, 1] for observations [..., obs]; the mode when deterministic."""
    logits, _ = self.net.apply(params, self.normalize(normalizer, obs))
    if deterministic:
      return self.dist.mode(logits)
    return self.dist.sample(logits, key)

  # -- state ---------------------------------------------------------------------------

  def init(self, key: jax.Array) -> TrainState:
    """A fresh TrainState for one seed."""
    k_net, k_env, k_run = jax.random.split(key, 3)
    obs_size = self.env.observation_size
    params = self.net.init(k_net, jnp.zeros((1, obs_size)))
    env_state = jax.vmap(self.env.reset)(jax.random.split(k_env, self.cfg.num_envs))
    return TrainState(
        params=params,
        opt_state=self.tx.init(params),
        normalizer=running_statistics.init_state(jnp.zeros((obs_size,))),
        env_state=env_state,
        episode_return=jnp.zeros(self.cfg.num_envs),
        rng=k_run,
        iteration=jnp.zeros((), jnp.int32),
    )

  def init_seeds(self, seeds) -> TrainState:
    """TrainStates for the given integer seeds, stacked on a leading axis."""
    # One jitted init per seed, then stacked: a vmapped init batches the
    # orthogonal initializer's QR, which deadlocked on the CPU backend (jax 0.10.2).
    init = jax.jit(self.init)
    states = [init(jax.random.PRNGKey(int(s))) for s in seeds]
    return jax.tree.map(lambda *xs: jnp.stack(xs), *states)

  # -- one iteration -------------------------------------------------------------------

  def _rollout(self, ts: TrainState, key):
    env, cfg = self.env, self.cfg

    def step(carry, k):
      env_state, ep_ret = carry
      logits, _ = self.net.apply(ts.params, self.normalize(ts.normalizer, env_state.obs))
      raw = self.dist.sample_no_postprocessing(logits, k)
      nxt = jax.vmap(env.step)(env_state, self.dist.postprocess(raw))
      ep_ret = ep_ret + nxt.reward
      done = nxt.done
      out = {
          "obs": env_state.obs,
          "raw_action": raw,
          "log_prob": self.dist.log_prob(logits, raw),
          "reward": nxt.reward,
          "done": done,
          "truncation": nxt.info["truncation"],
          "terminal_obs": nxt.info["terminal_obs"],
          "finished_return": ep_ret * done,
          "success": nxt.metrics["success"],
          "collision": nxt.metrics["collision"],
          "finished_length": nxt.info["episode_end"]["steps"] * done,
      }
      return (nxt, ep_ret * (1.0 - done)), out

    (env_state, ep_ret), traj = jax.lax.scan(step, (ts.env_state, ts.episode_return),
                                              jax.random.split(key, cfg.rollout_length))
    return env_state, ep_ret, traj

  def iteration(self, ts: TrainState):
    """One PPO iteration for one seed: (new TrainState, metrics dict of scalars)."""
    cfg = self.cfg
    rng, k_roll, k_sgd = jax.random.split(ts.rng, 3)
    env_state, ep_ret, traj = self._rollout(ts, k_roll)

    normalizer = ts.normalizer
    if cfg.normalize_observations:
      normalizer = running_statistics.update(normalizer, traj["obs"].reshape(-1, traj["obs"].shape[-1]))
    obs_n = self.normalize(normalizer, traj["obs"])
    _, values = self.net.apply(ts.params, obs_n)
    _, next_values = self.net.apply(ts.params, self.normalize(normalizer, traj["terminal_obs"]))
    adv, target = compute_gae(traj["reward"], values, next_values, traj["done"], traj["truncation"],
                              cfg.gamma, cfg.gae_lambda)

    batch = {"obs": obs_n, "raw_action": traj["raw_action"], "log_prob": traj["log_prob"],
             "advantage": adv, "target": target}
    batch = jax.tree.map(lambda x: x.reshape((cfg.batch_size,) + x.shape[2:]), batch)
    n_mb = cfg.batch_size // cfg.minibatch_size
    loss_fn = functools.partial(ppo_loss, apply_fn=self.net.apply, dist=self.dist, clip_eps=cfg.clip_eps,
                                vf_coef=cfg.vf_coef, ent_coef=cfg.entropy_coef)
    grad_fn = jax.grad(lambda p, b, k: loss_fn(p, batch=b, key=k), has_aux=True)

    def sgd_step(carry, mb):
      params, opt_state, key = carry
      key, k = jax.random.split(key)
      grads, metrics = grad_fn(params, mb, k)
      updates, opt_state = self.tx.update(grads, opt_state, params)
      metrics["loss/grad_norm"] = jnp.sqrt(sum(jnp.sum(g**2) for g in jax.tree.leaves(grads)))
      return (optax.apply_updates(params, updates), opt_state, key), metrics

    def epoch(carry, k):
      k_perm, k_loss = jax.random.split(k)
      perm = jax.random.permutation(k_perm, cfg.batch_size)
      mbs = jax.tree.map(lambda x: x[perm].reshape((n_mb, cfg.minibatch_size) + x.shape[1:]), batch)
      params, opt_state = carry
      (params, opt_state, _), metrics = jax.lax.scan(sgd_step, (params, opt_state, k_loss), mbs)
      return (params, opt_state), metrics

    (params, opt_state), loss_metrics = jax.lax.scan(epoch, (ts.params, ts.opt_state),
                                                     jax.random.split(k_sgd, cfg.epochs))
    episodes = jnp.sum(traj["done"])
    per_episode = lambda x: jnp.sum(x) / jnp.maximum(episodes, 1.0)
    metrics = {k: jnp.mean(v) for k, v in loss_metrics.items()}
    metrics.update({
        "loss/explained_variance": explained_variance(values.reshape(-1), target.reshape(-1)),
        "train/episodes": episodes,
        "train/episode_return": per_episode(traj["finished_return"]),
        "train/episode_length": per_episode(traj["finished_length"]),
        "train/success_rate": per_episode(traj["success"]),
        "train/collisions_per_step": jnp.mean(traj["collision"]),
        "train/reward_per_step": jnp.mean(traj["reward"]),
    })
    new = TrainState(params=params, opt_state=opt_state, normalizer=normalizer, env_state=env_state,
                     episode_return=ep_ret, rng=rng, iteration=ts.iteration + 1)
    return new, metrics

  # -- many iterations, many seeds -------------------------------------------------------

  @functools.cached_property
  def _compiled(self) -> dict:
    return {}

  def compile(self, ts: TrainState, iterations: int) -> float:
    """Compiles the `iterations`-iteration program for states shaped like `ts`; returns seconds taken."""
    key = (iterations, jax.tree.leaves(ts.params)[0].shape[0])  # iterations, seeds
    if key in self._compiled:
      return 0.0

    def many(ts):
      return jax.lax.scan(lambda s, _: self.iteration(s), ts, None, length=iterations)

    t0 = time.perf_counter()
    jitted = jax.jit(jax.vmap(many, out_axes=(0, 1)), donate_argnums=0)
    self._compiled[key] = jitted.lower(ts).compile()
    return time.perf_counter() - t0

  def run(self, ts: TrainState, iterations: int):
    """`iterations` iterations of every seed in one compiled call (`ts` is donated).

    Returns the new (stacked) TrainState and metrics of shape [iterations, seeds].
    """
    self.compile(ts, iterations)
    return self._compiled[(iterations, jax.tree.leaves(ts.params)[0].shape[0])](ts)
