"""The jitted PPO training iteration and the outer loop over iterations.

One iteration (pure, one seed):

1. rollout: `lax.scan` over `rollout_length` steps of `num_envs` vmapped envs,
   sampling from the tanh-Gaussian policy on normalized observations;
2. update the observation normalizer with the rollout's observations;
3. values of every observation and of every pre-reset `terminal_obs`, GAE;
4. `epochs` passes of shuffled minibatches through the clipped PPO loss,
   optax (grad-norm clip + Adam).

`Trainer.run` loops over `iterations_per_call` iterations inside one jitted call
and vmaps over seeds (or, with ``seed_loop="map"``, `lax.map`s them in turn):
the leading axis of every `TrainState` leaf is the seed.

With ``encoder="online"`` the rollout also steps the grid-cell encoder and the
policy reads its prediction, and the encoder learns beside PPO
(`eden_jax.encoder.online` says how).
"""

from __future__ import annotations

import dataclasses
import functools
import time

import flax.struct
import jax
import jax.numpy as jnp
import numpy as np
import optax
from brax.training.acme import running_statistics

from eden_jax.encoder.online import EncoderState, GroundTruthCode, OnlineEncoder, step_size
from eden_jax.envs.wrappers import AutoReset, batch_step
from eden_jax.masked_rows import map_masked_rows
from eden_jax.ppo.config import TrainConfig
from eden_jax.ppo.hparams import HParams
from eden_jax.ppo.losses import compute_gae, explained_variance, ppo_loss
from eden_jax.ppo.policies import make_policy

# Env metrics counted per step when the env reports them (the physics tier's Twist clipping and unstable steps).
_EVENTS = ("twist_clipped", "physics_nonfinite")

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
  encoder: EncoderState | None = None  # the online encoder (None when the policy reads the ground truth)
  policy_carry: tuple | None = None  # the recurrent policy's per-env LSTM carries (None for the MLP policy)


@dataclasses.dataclass(frozen=True, eq=False)
class Trainer:
  """Builds the pure functions of one configuration (`env` must auto-reset)."""

  env: object
  cfg: TrainConfig
  encoder_params: dict | None = None  # a trained encoder to start the online one from

  def __post_init__(self):
    online = OnlineEncoder(self.env, self.cfg, self.encoder_params) if self.cfg.online_encoder is not None else None
    object.__setattr__(self, "online", online)  # the online encoder, or None (evaluation and rendering read it)
    object.__setattr__(self, "code", online or GroundTruthCode())  # what the policy reads as its code
    object.__setattr__(self, "explore_envs", self.code.explore_envs)
    images = self.cfg.env.modality == "image"  # observations {"image": uint8, "vector": ...}
    object.__setattr__(self, "images", images)
    if images and self.cfg.network.policy == "mlp" and isinstance(self.env, AutoReset) and self.env.terminal_obs:
      # The terminal image is read only for truncated episodes (`_rollout`), not rendered every step.
      object.__setattr__(self, "env", self.env.deferred())
    family, dist = make_policy(self.cfg, self.env.action_size)  # eden_jax.ppo.policies
    object.__setattr__(self, "family", family)
    object.__setattr__(self, "net", family.net)
    object.__setattr__(self, "dist", dist)
    object.__setattr__(self, "recurrent", family.sequences)  # a policy with memory, trained on whole sequences
    ppo = self.cfg.ppo
    updates = ppo.total_iterations * ppo.epochs * (ppo.batch_size // ppo.minibatch_size)
    # Adam at a unit step size (annealed or not); `_apply` scales its updates by the program's learning rate
    # (`HParams`), which is then a number the compiled program reads, not a constant baked into it. Not
    # optax.inject_hyperparams: it adds the rate to the optimizer state, whose new tree would no longer
    # restore any checkpoint written before; scaling the updates keeps the state as it was.
    tx = optax.chain(optax.clip_by_global_norm(self.cfg.ppo.max_grad_norm),
                     optax.adam(step_size(1.0, self.cfg.ppo.anneal_lr, updates), eps=1e-5))
    object.__setattr__(self, "tx", tx)

  def _apply(self, grads, opt_state, params, learning_rate):
    """One optimizer step of the policy: (new params, new optimizer state)."""
    updates, opt_state = self.tx.update(grads, opt_state, params)
    updates = jax.tree.map(lambda u: u * learning_rate, updates)
    return optax.apply_updates(params, updates), opt_state

  @property
  def _terminal_chunk(self) -> int:
    """Truncated envs whose terminal image is rendered per loop pass: a 32nd of the envs (MiniWorld's
    400-step episodes truncate ~1 env in 400 per step once they are out of step)."""
    return max(1, self.cfg.ppo.num_envs // 32)

  # -- policy --------------------------------------------------------------------------

  def normalize(self, normalizer, obs):
    """Normalized observations; an image observation's uint8 image passes untouched (the CNN scales it)."""
    if not self.cfg.ppo.normalize_observations:
      return obs
    if self.images:
      return {**obs, "vector": running_statistics.normalize(obs["vector"], normalizer, max_abs_value=OBS_CLIP)}
    return running_statistics.normalize(obs, normalizer, max_abs_value=OBS_CLIP)

  def _vector(self, obs):
    return obs["vector"] if self.images else obs

  def _values(self, params, obs_n):
    return self.net.apply(params, obs_n)[1]

  def policy(self, params, normalizer, obs, key, deterministic: bool = False):
    """Actions in [-1, 1] for observations [..., obs]; the mode when deterministic (MLP and CNN policies)."""
    if self.recurrent:
      raise ValueError("the recurrent policy needs its carry: use Trainer.act")
    return self.act(params, normalizer, None, obs, None, key, deterministic)[1]

  def initial_policy_carry(self, n: int):
    """The policy's carry for `n` envs (None for a policy without memory)."""
    return self.family.initial_carry(n)

  def act(self, params, normalizer, carry, obs, start, key, deterministic: bool = False):
    """(carry, actions in [-1, 1]) for a batch of observations [B, ...]; `start` [B] marks episode starts
    (the recurrent policy's carry is reset there); the mode when deterministic."""
    carry, logits, _ = self.family.step(params, carry, self.normalize(normalizer, obs), start)
    return carry, self.dist.mode(logits) if deterministic else self.dist.sample(logits, key)

  # -- state ---------------------------------------------------------------------------

  def init(self, key: jax.Array) -> TrainState:
    """A fresh TrainState for one seed."""
    k_net, k_env, k_run = jax.random.split(key, 3)
    envs = self.cfg.ppo.num_envs + self.explore_envs  # the policy's, then the random agent's (encoder_explore_envs)
    env_state = jax.vmap(self.env.reset)(jax.random.split(k_env, envs))
    params = self.family.init(k_net, env_state.obs)
    obs_size = self._vector(env_state.obs).shape[-1]
    encoder = self.code.init(jax.random.fold_in(key, 7), env_state)
    return TrainState(
        encoder=encoder,
        params=params,
        opt_state=self.tx.init(params),
        # Strongly typed (brax's std_eps is a weak-typed scalar): a restored checkpoint's arrays are, and jit
        # compiles separately for the two, so a resume would miss the fresh run's compiled program.
        normalizer=jax.tree.map(lambda x: jnp.asarray(x, jnp.result_type(x)),
                                running_statistics.init_state(jnp.zeros((obs_size,)))),
        env_state=env_state,
        episode_return=jnp.zeros(envs),
        rng=k_run,
        iteration=jnp.zeros((), jnp.int32),
        policy_carry=self.initial_policy_carry(self.cfg.ppo.num_envs),
    )

  def init_seeds(self, seeds) -> TrainState:
    """TrainStates for the given integer seeds, stacked on a leading axis."""
    # One jitted init per seed, then stacked: a vmapped init batches the
    # orthogonal initializer's QR, which deadlocked on the CPU backend (jax 0.10.2).
    init = jax.jit(self.init)
    states = [init(jax.random.PRNGKey(int(s))) for s in seeds]
    # Committed to the default device, as a restored checkpoint's arrays are: jit compiles separately for
    # committed and uncommitted arguments, so otherwise a resume compiled the training program again instead
    # of finding the fresh run's in the persistent compilation cache.
    return jax.device_put(jax.tree.map(lambda *xs: jnp.stack(xs), *states), jax.devices()[0])

  def abstract_seeds(self, seeds) -> TrainState:
    """What `init_seeds(seeds)` would return, as shapes and dtypes (`jax.eval_shape`), without running or
    compiling it: the template `checkpoint.restore` needs. A real init, only for its shapes, compiled and ran
    every env's reset: ~2.5 s of the encoder CLI's small runs on a 2-core CPU, and 51 of the 78 s that a
    4-episode evaluate of a 5-seed image run of 4,096 envs a seed took there."""
    seeds = list(seeds)
    return jax.eval_shape(lambda: self.init_seeds(seeds))

  # -- one iteration -------------------------------------------------------------------

  def _rollout(self, ts: TrainState, key, w):
    env, cfg, code = self.env, self.cfg, self.code
    enc_params = None if ts.encoder is None else ts.encoder.params

    def step(carry, k):
      env_state, ep_ret, enc_carry, pol_carry = carry
      enc_carry, obs, extra, view = code.read(enc_params, enc_carry, env_state, w)  # the code the policy reads
      start = (env_state.info["steps"] == 0).astype(jnp.float32)  # resets a recurrent policy's memory
      pol_carry, logits, value = self.family.step(ts.params, pol_carry, self.normalize(ts.normalizer, obs), start)
      if self.family.sequences:
        extra["start"] = start
      k, k_explore = code.split_key(k)
      raw = self.dist.sample_no_postprocessing(logits, k)
      action = code.explore(self.dist.postprocess(raw), k_explore)  # the explorer envs act at random
      nxt = batch_step(env)(env_state, action)
      ep_ret = ep_ret + nxt.reward
      done = nxt.done
      terminal_obs = code.terminal(nxt.info.get("terminal_obs"), view)  # absent for images (below)
      if self.recurrent:
        # The value of the observation the transition reached, read with the carry that saw this step.
        extra["value"] = value
        extra["next_value"] = self.family.step(ts.params, pol_carry, self.normalize(ts.normalizer, terminal_obs),
                                               jnp.zeros_like(done))[2]
        terminal_obs = None
      elif self.images:
        # Images: the values come from the rollout's own forward passes, so that no second image
        # buffer (the terminal observations) is stored and no extra pass over the rollout is made.
        # V(terminal obs) is V(obs[t + 1]) unless the episode ended; of the ended ones only the truncated
        # need it (a terminated step does not bootstrap), so only their terminal images are rendered and
        # valued (`masked_rows`); `iteration` takes the others from the next step's value.
        extra["value"] = value
        extra["truncated_value"] = map_masked_rows(
            lambda ended: self._values(ts.params, self.normalize(ts.normalizer,
                                                                 jax.vmap(env.terminal_observation)(ended))),
            nxt.info["truncation"] > 0, self._terminal_chunk, nxt.info["ended"])
      out = {
          "obs": obs,
          "raw_action": raw,
          "log_prob": self.dist.log_prob(logits, raw),
          "reward": nxt.reward,
          "done": done,
          "truncation": nxt.info["truncation"],
          "terminal_obs": terminal_obs,
          "finished_return": ep_ret * done,
          "success": nxt.metrics["success"],
          "collision": nxt.metrics["collision"],
          "finished_length": nxt.info["episode_end"]["steps"] * done,
          **{f"event/{k}": nxt.metrics[k] for k in _EVENTS if k in nxt.metrics},
          **extra,
      }
      return (nxt, ep_ret * (1.0 - done), enc_carry, pol_carry), out

    enc_carry = None if ts.encoder is None else ts.encoder.carry
    init = (ts.env_state, ts.episode_return, enc_carry, ts.policy_carry)
    keys = jax.random.split(key, cfg.ppo.rollout_length)
    (env_state, ep_ret, enc_carry, pol_carry), traj = jax.lax.scan(step, init, keys)
    return env_state, ep_ret, (enc_carry, pol_carry), traj

  def _bootstrap_values(self, ts: TrainState, normalizer, obs_n, env_state, traj, last_obs=None):
    """V(obs[t]) and V(terminal obs[t]) [T, B] of a rollout (`losses.compute_gae` says what each is for);
    `env_state` is the state after the rollout, `obs_n` its observations normalized by `normalizer`.

    Where the code read has a stale terminal code (the online encoder: `GroundTruthCode.stale_terminal_code`),
    `last_obs` is the policy's view of `env_state` (its code part mixed with the encoder's prediction there), and
    the value of a step that did not end an episode is V(obs[t + 1]), the observation the policy read next: the
    env's terminal observation has the code of the pose reached, but the prediction mixed into it is the one of
    the pose left (the encoder has not read the new pose's landmarks yet), a code one step stale that would hide
    the progress of every step from the critic."""
    if self.code.stale_terminal_code:  # MLP policy only (validate refuses the recurrent one and images with it)
      values = self._values(ts.params, obs_n)
      last = self._values(ts.params, self.normalize(normalizer, last_obs))
      ended = self._values(ts.params, self.normalize(normalizer, traj["terminal_obs"]))
      following = jnp.concatenate([values[1:], last[None]])  # V(obs[t + 1])
      return values, jnp.where(traj["done"] > 0, ended, following)
    if self.images:
      values = traj["value"]
      last = self._values(ts.params, self.normalize(ts.normalizer, env_state.obs))  # V(obs[T])
      following = jnp.concatenate([values[1:], last[None]])  # V(obs[t + 1])
      return values, jnp.where(traj["truncation"] > 0, traj["truncated_value"], following)
    if self.recurrent:
      return traj["value"], traj["next_value"]
    return (self._values(ts.params, obs_n),
            self._values(ts.params, self.normalize(normalizer, traj["terminal_obs"])))

  def iteration(self, ts: TrainState, hp: HParams | None = None):
    """One PPO iteration for one seed under the settings `hp` (default: the config's): (new TrainState,
    metrics dict of scalars)."""
    cfg, code = self.cfg, self.code
    hp = HParams.of(cfg) if hp is None else hp
    rng, k_roll, k_sgd = jax.random.split(ts.rng, 3)
    w = code.weight(ts.iteration)
    env_state, ep_ret, (enc_carry, pol_carry), traj = self._rollout(ts, k_roll, w)
    full_traj = traj  # the encoder's update reads every env's sequence; PPO and the metrics the policy's envs
    if self.explore_envs:
      traj = jax.tree.map(lambda x: x[:, :cfg.ppo.num_envs], traj)
      env_state_policy = jax.tree.map(lambda x: x[:cfg.ppo.num_envs], env_state)
    else:
      env_state_policy = env_state

    normalizer = ts.normalizer
    if cfg.ppo.normalize_observations:
      vec = self._vector(traj["obs"])
      normalizer = running_statistics.update(normalizer, vec.reshape(-1, vec.shape[-1]))
    obs_n = self.normalize(normalizer, traj["obs"])
    last_obs = code.policy_view(None if ts.encoder is None else ts.encoder.params, enc_carry, env_state, w,
                                cfg.ppo.num_envs)
    values, next_values = self._bootstrap_values(ts, normalizer, obs_n, env_state_policy, traj, last_obs)
    adv, target = compute_gae(traj["reward"], values, next_values, traj["done"], traj["truncation"],
                              hp.gamma, hp.gae_lambda)
    batch = {"obs": obs_n, "raw_action": traj["raw_action"], "log_prob": traj["log_prob"],
             "advantage": adv, "target": target}
    loss_fn = functools.partial(ppo_loss, apply_fn=self.net.apply, dist=self.dist, clip_eps=hp.clip_eps,
                                vf_coef=hp.vf_coef, ent_coef=hp.entropy_coef)
    lr = hp.learning_rate

    enc_metrics = {}
    if code.joint:  # the PPO loss's gradient reaches the encoder: one update of both
      params, opt_state, encoder, loss_metrics = self._joint_update(ts, traj, batch, normalizer, loss_fn, k_sgd, lr,
                                                                    enc_carry)
    else:
      if self.family.sequences:
        batch["start"] = traj["start"]
      params, opt_state, loss_metrics = self._policy_update(ts, batch, loss_fn, k_sgd, lr)
      encoder, enc_metrics = code.update_state(ts.encoder, enc_carry, full_traj, jax.random.fold_in(k_sgd, 1))

    episodes = jnp.sum(traj["done"])
    per_episode = lambda x: jnp.sum(x) / jnp.maximum(episodes, 1.0)
    metrics = {k: jnp.mean(v) for k, v in loss_metrics.items()}
    metrics.update(enc_metrics)
    metrics.update({
        "loss/explained_variance": explained_variance(values.reshape(-1), target.reshape(-1)),
        "train/episodes": episodes,
        "train/episode_return": per_episode(traj["finished_return"]),
        "train/episode_length": per_episode(traj["finished_length"]),
        "train/success_rate": per_episode(traj["success"]),
        "train/collisions_per_step": jnp.mean(traj["collision"]),
        "train/reward_per_step": jnp.mean(traj["reward"]),
        **{f"train/{k[6:]}_per_step": jnp.mean(v) for k, v in traj.items() if k.startswith("event/")},
    })
    metrics.update(code.rollout_metrics(traj, full_traj, w, cfg.ppo.num_envs))
    new = TrainState(params=params, opt_state=opt_state, normalizer=normalizer, env_state=env_state,
                     episode_return=ep_ret, rng=rng, iteration=ts.iteration + 1, encoder=encoder,
                     policy_carry=pol_carry)
    return new, metrics

  def _rows_sharded(self, tree, axis: int):
    """`tree` constrained to be split over the mesh's devices along `axis` (under `--shard envs` on several
    devices; a no-op otherwise), so that each device computes its share of a minibatch instead of all of it."""
    p = self._placement
    if p.get("layout") != "envs" or p["mesh"].devices.size == 1:
      return tree
    from jax.sharding import NamedSharding, PartitionSpec

    from eden_jax.ppo.distribute import AXIS

    spec = NamedSharding(p["mesh"], PartitionSpec(*([None] * axis), AXIS))
    return jax.tree.map(lambda x: jax.lax.with_sharding_constraint(x, spec), tree)

  def _minibatch_epochs(self, learner, data: dict, key, step_fn, carry0=None):
    """The one update loop: `epochs` passes over shuffled minibatches of `data`, `step_fn(learner, minibatch,
    c0, key) -> (learner, metrics)` on each; `learner` is what the steps update (params and optimizer states).

    How the minibatches are cut is the policy's: without `carry0`, transitions (`data` [T, B, ...] flattened,
    `minibatch_size` rows each); with it (a recurrent policy or the encoder: their carries at the rollout's
    start, [B, ...]), whole env sequences ([T, envs_per_mb, ...], `minibatch_size // rollout_length` envs
    each, `c0` their carries)."""
    cfg = self.cfg
    sequences = carry0 is not None
    if sequences:
      envs_per_mb = cfg.ppo.minibatch_size // cfg.ppo.rollout_length
      n_mb = cfg.ppo.num_envs // envs_per_mb
    else:
      data = jax.tree.map(lambda x: x.reshape((cfg.ppo.batch_size,) + x.shape[2:]), data)
      n_mb = cfg.ppo.batch_size // cfg.ppo.minibatch_size

    def sgd_step(carry, xs):
      learner, key = carry
      mb, c0 = xs
      key, k = jax.random.split(key)
      learner, metrics = step_fn(learner, mb, c0, k)
      return (learner, key), metrics

    def epoch(learner, k):
      k_perm, k_loss = jax.random.split(k)
      if sequences:
        perm = jax.random.permutation(k_perm, cfg.ppo.num_envs).reshape(n_mb, envs_per_mb)
        mbs = jax.tree.map(lambda x: jnp.moveaxis(x[:, perm], 1, 0), data)  # [n_mb, T, envs_per_mb, ...]
        c0s = jax.tree.map(lambda c: c[perm], carry0)
        mbs, c0s = self._rows_sharded(mbs, 2), self._rows_sharded(c0s, 1)
      else:
        perm = jax.random.permutation(k_perm, cfg.ppo.batch_size)
        mbs = jax.tree.map(lambda x: x[perm].reshape((n_mb, cfg.ppo.minibatch_size) + x.shape[1:]), data)
        mbs, c0s = self._rows_sharded(mbs, 1), None
      (learner, _), metrics = jax.lax.scan(sgd_step, (learner, k_loss), (mbs, c0s))
      return learner, metrics

    return jax.lax.scan(epoch, learner, jax.random.split(key, cfg.ppo.epochs))

  def _policy_update(self, ts: TrainState, batch: dict, loss_fn, key, lr):
    """PPO on the policy alone: transitions for a feed-forward policy; for the recurrent one whole env
    sequences, unrolled from the carries it had when the rollout began (backpropagation through the rollout,
    resets where episodes start)."""
    loss = lambda p, mb, c0, k: loss_fn(p, apply_fn=self.family.loss_apply(mb, c0), batch=mb, key=k)
    grad_fn = jax.grad(loss, has_aux=True)

    def step(learner, mb, c0, k):
      params, opt_state = learner
      grads, metrics = grad_fn(params, mb, c0, k)
      params, opt_state = self._apply(grads, opt_state, params, lr)
      metrics["loss/grad_norm"] = optax.tree_utils.tree_norm(grads)
      return (params, opt_state), metrics

    carry0 = ts.policy_carry if self.family.sequences else None
    (params, opt_state), metrics = self._minibatch_epochs((ts.params, ts.opt_state), batch, key, step, carry0)
    return params, opt_state, metrics

  def _joint_update(self, ts: TrainState, traj: dict, batch: dict, normalizer, loss_fn, key, lr, enc_carry):
    """PPO + encoder MSE on minibatches of whole env sequences, the policy's input recomputed by the encoder;
    (policy params, optimizer state, the new EncoderState with the carry `enc_carry`, metrics)."""
    cfg, online = self.cfg, self.online
    seqs = {**{k: v for k, v in batch.items() if k != "obs"}, "gt_obs": traj["gt_obs"],
            "mix_weight": traj["mix_weight"],
            "inputs": traj["enc_input"], "starts": traj["start"], "targets": traj["target"]}

    def total_loss(joint, mb, c0, k):
      policy_params, enc_params = joint
      mse, obs = online.policy_input(enc_params, c0, mb)
      obs = self.normalize(normalizer, obs)
      flat = {"obs": obs, **{n: mb[n] for n in ("raw_action", "log_prob", "advantage", "target")}}
      flat = jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:]), flat)
      loss, metrics = loss_fn(policy_params, batch=flat, key=k)
      metrics["encoder/loss"] = mse
      return loss + cfg.online_encoder.loss_coef * mse, metrics

    grad_fn = jax.grad(total_loss, has_aux=True)

    def step(learner, mb, c0, k):
      pp, po, ep, eo = learner
      (g_p, g_e), metrics = grad_fn((pp, ep), mb, c0, k)
      pp_new, po = self._apply(g_p, po, pp, lr)
      ep_new, eo = online.apply_gradients(g_e, eo, ep)
      metrics["loss/grad_norm"] = optax.tree_utils.tree_norm(g_p)
      metrics["encoder/grad_norm"] = optax.tree_utils.tree_norm(g_e)
      return (pp_new, po, ep_new, eo), metrics

    init = (ts.params, ts.opt_state, ts.encoder.params, ts.encoder.opt_state)
    (pp, po, ep, eo), metrics = self._minibatch_epochs(init, seqs, key, step, ts.encoder.carry)
    return pp, po, EncoderState(params=ep, opt_state=eo, carry=enc_carry), metrics

  # -- many iterations, many seeds -------------------------------------------------------

  @functools.cached_property
  def _compiled(self) -> dict:
    return {}

  @functools.cached_property
  def _placement(self) -> dict:
    return {}  # "mesh", "layout", "sharding": set by `distribute`

  def distribute(self, ts: TrainState, devices: int = 1, layout: str = "envs") -> TrainState:
    """`ts` placed on a mesh of `devices` devices with `layout` (`eden_jax.ppo.distribute`); later `run`s
    keep it there. Any TrainState of this trainer can be placed, e.g. one restored from a checkpoint written
    on another device count."""
    from eden_jax.ppo import distribute

    num_seeds = jax.tree.leaves(ts.params)[0].shape[0]
    distribute.check_layout(self.cfg.ppo.num_envs, num_seeds, devices, layout)
    mesh = distribute.make_mesh(distribute.device_count(devices))
    sharding = distribute.state_sharding(ts, mesh, layout)
    self._placement.update(mesh=mesh, layout=layout, sharding=sharding)
    return distribute.place(ts, sharding)

  def _key(self, ts: TrainState, iterations: int):
    p = self._placement
    return (iterations, jax.tree.leaves(ts.params)[0].shape[0], p.get("layout"),
            None if "mesh" not in p else p["mesh"].devices.size)

  def compile(self, ts: TrainState, iterations: int) -> float:
    """Compiles the program of up to `iterations` iterations for states shaped like `ts`; returns seconds taken.

    The program is a `while_loop` of `count` iterations (`count` <= `iterations`, an argument of the program)
    writing each one's metrics into rows of [iterations] buffers (the rows past `count` stay zero; `run` drops
    them), so a run whose last call is shorter (total steps not a multiple of iterations-per-call) uses the same
    compiled program instead of compiling a second one. The iteration is traced once: `step`'s trace gives both
    the metrics' shapes and the loop's body."""
    key = self._key(ts, iterations)
    if key in self._compiled:
      return 0.0
    step = jax.jit(self.iteration)  # one trace, shared by the metrics' shapes and the loop's body

    def many(ts, count, hp):
      shapes = jax.eval_shape(step, ts, hp)[1]
      rows = jax.tree.map(lambda a: jnp.zeros((iterations,) + a.shape, a.dtype), shapes)

      def body(carry):
        i, s, rows = carry
        s, m = step(s, hp)
        return i + 1, s, jax.tree.map(lambda r, x: r.at[i].set(x), rows, m)

      _, ts, rows = jax.lax.while_loop(lambda c: c[0] < count, body, (jnp.zeros((), jnp.int32), ts, rows))
      return ts, rows

    t0 = time.perf_counter()
    shard = {}
    if "sharding" in self._placement:
      from jax.sharding import NamedSharding, PartitionSpec

      rep = NamedSharding(self._placement["mesh"], PartitionSpec())
      shard = dict(in_shardings=(self._placement["sharding"], rep, rep),
                   out_shardings=(self._placement["sharding"], rep))
    num_seeds = key[1]
    if self.cfg.run.seed_loop == "map" and num_seeds > 1:  # in turn; metrics [seeds, iters] -> [iters, seeds]
      def seeds(ts, count, hp):
        ts, metrics = jax.lax.map(lambda th: many(th[0], count, th[1]), (ts, hp))
        return ts, jax.tree.map(lambda m: jnp.swapaxes(m, 0, 1), metrics)
    else:
      seeds = jax.vmap(many, in_axes=(0, None, 0), out_axes=(0, 1))
    jitted = jax.jit(seeds, donate_argnums=0, **shard)
    self._compiled[key] = jitted.lower(ts, jnp.int32(iterations), HParams.of(self.cfg, num_seeds)).compile()
    return time.perf_counter() - t0

  def run(self, ts: TrainState, iterations: int, program: int | None = None, hparams: HParams | None = None):
    """`iterations` iterations of every seed in one compiled call (`ts` is donated).

    `program`: the length of the compiled program to run them in (at least `iterations`; default `iterations`).
    Calls of different lengths given one `program` share one compilation.
    `hparams`: the PPO settings of each member of the leading axis ([members] arrays; default: the config's
    for every seed); other values run in the same compiled program.
    Returns the new (stacked) TrainState and metrics of shape [iterations, seeds].
    """
    program = iterations if program is None else program
    if not 1 <= iterations <= program:
      raise ValueError(f"iterations must lie in 1..{program} (the program's length), not {iterations}")
    self.compile(ts, program)
    members = jax.tree.leaves(ts.params)[0].shape[0]
    hparams = HParams.of(self.cfg, members) if hparams is None else hparams
    if jax.tree.leaves(hparams)[0].shape != (members,):
      raise ValueError(f"hparams need one value per member ({members}), got shape "
                       f"{jax.tree.leaves(hparams)[0].shape}")
    ts, metrics = self._compiled[self._key(ts, program)](ts, np.int32(iterations), hparams)
    if iterations < program:
      metrics = jax.tree.map(lambda m: m[:iterations], metrics)
    return ts, metrics
