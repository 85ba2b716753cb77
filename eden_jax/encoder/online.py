"""The encoder trained online, inside the PPO training iteration (``--encoder online``).

Per rollout step and env (all inside the jitted iteration):

1. where the env's state is an episode's first step (``info['steps'] == 0``)
   the carry is reset to the paper's h0 from the ground-truth code there;
2. the encoder reads the landmark features + velocity and predicts the code;
3. the policy reads the env's observation with its first 74 entries (grid
   code + heading) replaced by (1 - w) ground truth + w prediction, w the
   schedule: 0 before `encoder_mix[0]`, 1 after `encoder_mix[1]` (fractions of
   the run's total steps), linear in between; with ``encoder_mix_mode='episode'``
   each episode reads instead either the prediction or the ground truth, the
   prediction where a uniform number drawn from the episode's start pose
   (the same all episode long) is below w: a share w of the episodes, and as
   w grows the episodes reading the prediction only ever gain more.

After the rollout, beside the PPO update, the encoder takes
`encoder_epochs` x `encoder_minibatches` Adam steps on the MSE of its
predictions over the rollout's sequences of `encoder_envs` envs picked at
random (and of every `encoder_explore_envs` env: the random agent's, which
PPO leaves out), unrolled from the carries it had when the rollout began
(truncated backpropagation through time, resets where episodes start).

With `encoder_rl_grad` the PPO loss's gradient also reaches the encoder: PPO
minibatches become whole env sequences, the policy's input is recomputed
from the encoder inside the loss, and the encoder's MSE (weight
`encoder_loss_coef`) is added to the PPO loss; the separate update is skipped.

The critic's value of the state a step reached is read from the observation
the policy reads there next (the next step's, or for the rollout's last step
the prediction at the state reached: `Trainer._policy_view`), its code made
by the encoder after reading that state's landmarks. Only truncated episodes
bootstrap from the env's pre-reset observation, whose code part mixes the
ground truth with the encoder's prediction of the step before (the landmarks
of that pose are not read: it would cost a second landmark sensor reading
every step). Bootstrapping every step that way showed the critic each step's
code one step stale, blind to the progress the code showed, and the policy
degraded as w grew.
"""

from __future__ import annotations

import flax.struct
import jax
import jax.numpy as jnp
import optax

from eden_jax.encoder.supervised import sequence_loss
from eden_jax.networks.grid_encoder import (GAZEBO_ENCODER, MINIWORLD_ENCODER, GridEncoder, initial_carry,
                                            init_encoder, reset_carry)

ARCHITECTURES = {"miniworld": MINIWORLD_ENCODER, "gazebo": GAZEBO_ENCODER}
# The encoder's input (OnlineEncoderConfig.input), in this order: landmark features (tags or objects) + velocity,
# or image features of the camera (the paper's DINO path, eden_jax.envs.visual_features) + velocity.
ENCODER_INPUTS = {"landmarks": ("landmarks", "velocity"), "visual": ("visual", "velocity")}
ENCODER_SENSORS = ENCODER_INPUTS["landmarks"]


def encoder_input_sensors(env) -> tuple[str, ...]:
  """The encoder input sensors `env` computes (landmarks preferred); ValueError if it computes neither set."""
  extra = env.unwrapped.config.extra_sensors
  for sensors in ENCODER_INPUTS.values():
    if all(n in extra for n in sensors):
      return sensors
  raise ValueError(f"the encoder needs the env's extra sensors {ENCODER_INPUTS['landmarks']} or "
                   f"{ENCODER_INPUTS['visual']}, not {extra}")


def encoder_sizes(env) -> tuple[int, int]:
  """(input size, output size) of an encoder for `env`: its input sensors' sizes; grid code + heading."""
  sensors = env.unwrapped.sensors
  return (sum(sensors.size(n) for n in encoder_input_sensors(env)),
          sensors.size("grid") + sensors.size("head_direction"))


@flax.struct.dataclass
class EncoderState:
  """The online encoder's part of a TrainState (one seed)."""

  params: dict
  opt_state: optax.OptState
  carry: tuple  # (c, h), each [num_envs, lstm_size]: the carry before the env's current state


def step_size(value: float, anneal: bool, updates: int):
  """Adam's step size: `value`, or with `anneal` a linear decay from it to 0 over `updates` steps."""
  return optax.linear_schedule(value, 0.0, max(updates, 1)) if anneal else value


class EncoderReader:
  """Steps an encoder per env and splices its prediction into the policy's observation."""

  def __init__(self, env, module):
    inner = env.unwrapped
    self.grid_cells = inner.sensors.size("grid")
    self.input_size, self.code_size = encoder_sizes(env)
    if inner.obs_sensors[:2] != ("grid", "head_direction"):
      raise ValueError("the encoder replaces the grid code: it needs the env's grid modality, "
                       f"not {inner.config.modality!r}")
    self.input_sensors = encoder_input_sensors(env)
    self.module = module
    self.lstm_size = module.cfg.lstm_size

  def fresh_carry(self, obs):
    return initial_carry(obs[..., :self.grid_cells], obs[..., self.grid_cells:self.code_size], self.lstm_size)

  def inputs(self, env_state):
    sens = env_state.info["sensors"]
    return jnp.concatenate([sens[n] for n in self.input_sensors], axis=-1)

  def step(self, params, carry, env_state):
    """(carry, prediction, input, start flag) for a batch of env states (carry reset at episode starts)."""
    obs = env_state.obs
    start = (env_state.info["steps"] == 0).astype(jnp.float32)
    carry = reset_carry(carry, start, obs[..., :self.grid_cells], obs[..., self.grid_cells:self.code_size])
    x = self.inputs(env_state)
    carry, pred = self.module.apply(params, carry, x)
    return carry, pred, x, start

  def mix(self, obs, pred, w):
    """The policy's observation: the code part of `obs` replaced by (1 - w) obs + w pred (`w` a scalar, or
    one weight per env: the shape of `obs` without its last axis)."""
    c = self.code_size
    w = jnp.asarray(w)
    if w.ndim:
      w = w[..., None]
    return jnp.concatenate([(1.0 - w) * obs[..., :c] + w * pred, obs[..., c:]], axis=-1)


class GroundTruthCode:
  """The code the policy reads, when it reads the ground truth: the env's observation as it is.

  The PPO loop (`eden_jax.ppo.training.Trainer`) reads the policy's code through this interface, which
  `OnlineEncoder` implements too, so that the loop has no branch on whether an encoder is there:

  - `init(key, env_state)`: the reader's part of a seed's TrainState (`EncoderState`, or None);
  - `weight(iteration)`: the schedule's mix weight w (ground truth: 0);
  - `read(enc_params, carry, env_state, w)` -> (carry, obs the policy reads, extras for the rollout's record,
    view): one rollout step; `terminal(terminal_obs, view)` the terminal observation as the policy would read it;
  - `explore_envs`, `split_key(key)` -> (policy key, explorer key or None), `explore(action, key)`: the envs
    driven by the random agent instead of the policy (the last `explore_envs`);
  - `policy_view(enc_params, carry, env_state, w, envs)`: the policy's view of the state a rollout reached (for
    the bootstrap; None where it is the env's observation), and `stale_terminal_code`: the terminal observation's
    code is a step stale, so steps that did not end an episode bootstrap from the next observation instead;
  - `joint`: the PPO loss's gradient reaches the encoder (the loop's joint update); otherwise
    `update_state(es, carry, traj, key)` -> (new EncoderState or None, metrics) is the reader's own update
    (`carry`: the one the rollout ended with);
  - `rollout_metrics(traj, full_traj, w, envs)`: what the reader adds to an iteration's metrics.
  """

  explore_envs = 0
  stale_terminal_code = False
  joint = False

  def init(self, key, env_state):
    return None

  def weight(self, iteration):
    return jnp.zeros(())

  def read(self, enc_params, carry, env_state, w):
    return carry, env_state.obs, {}, None

  def terminal(self, terminal_obs, view):
    return terminal_obs

  def split_key(self, key):
    return key, None

  def explore(self, action, key):
    return action

  def policy_view(self, enc_params, carry, env_state, w, envs):
    return None

  def update_state(self, es, carry, traj, key):
    return None, {}

  def rollout_metrics(self, traj, full_traj, w, envs) -> dict:
    return {}


class OnlineEncoder(EncoderReader):
  """The pure functions of the online encoder for one env and training config; the code the policy reads while
  the encoder learns (the interface of `GroundTruthCode`)."""

  stale_terminal_code = True  # see the module docstring: the terminal observation mixes the last step's prediction

  def __init__(self, env, cfg, params=None):
    self.arch = ARCHITECTURES[cfg.online_encoder.arch]
    super().__init__(env, GridEncoder(self.arch))
    self.cfg = cfg
    self.initial_params = params  # a trained encoder to start from, or None
    enc = cfg.online_encoder
    self.explore_envs = enc.explore_envs  # the last envs: the random agent's
    self.joint = enc.rl_grad
    # The encoder's Adam steps per iteration.
    per_iteration = (cfg.ppo.epochs * (cfg.ppo.batch_size // cfg.ppo.minibatch_size) if enc.rl_grad
                     else enc.epochs * enc.minibatches)
    self.tx = optax.chain(optax.clip_by_global_norm(cfg.ppo.max_grad_norm),
                          optax.adam(step_size(cfg.online_encoder.learning_rate, cfg.ppo.anneal_lr,
                                               cfg.ppo.total_iterations * per_iteration)))

  def init(self, key, env_state) -> EncoderState:
    params = self.initial_params
    if params is None:
      _, params = init_encoder(key, self.arch, self.input_size)
    return EncoderState(params=params, opt_state=self.tx.init(params), carry=self.fresh_carry(env_state.obs))

  def env_weights(self, env_state, w):
    """The mix weight of each env of a batch: `w` itself (blend), or 1/0 per episode (episode mode: 1 where
    the episode's uniform number, a hash of its start pose, is below `w`)."""
    if self.cfg.online_encoder.mix_mode == "blend":
      return w
    bits = jax.lax.bitcast_convert_type(env_state.info["start_pose"], jnp.uint32)  # [B, 3]

    def uniform(b):
      key = jax.random.PRNGKey(0x5EED)
      for i in range(3):
        key = jax.random.fold_in(key, b[i])
      return jax.random.uniform(key)

    return (jax.vmap(uniform)(bits) < w).astype(jnp.float32)

  # -- the code the policy reads (GroundTruthCode's interface) ---------------------------------------------------

  def weight(self, iteration):
    return self.mix_weight(iteration)

  def read(self, enc_params, carry, env_state, w):
    """One rollout step: the encoder reads the envs' landmarks; the policy's observation mixes its prediction."""
    obs = env_state.obs
    carry, pred, x, start = self.step(enc_params, carry, env_state)
    target = obs[..., :self.code_size]
    w_env = self.env_weights(env_state, w)  # the schedule's w, or per episode 0/1
    extra = {"enc_input": x, "start": start, "target": target, "enc_sq_error": jnp.mean((pred - target) ** 2, axis=-1)}
    if self.joint:  # the joint loss recomputes the policy's input from the encoder
      extra["gt_obs"] = obs
      extra["mix_weight"] = jnp.broadcast_to(w_env, start.shape)
    return carry, self.mix(obs, pred, w_env), extra, (pred, w_env)

  def terminal(self, terminal_obs, view):
    pred, w_env = view
    return self.mix(terminal_obs, pred, w_env)  # see the module docstring on this choice

  def split_key(self, key):
    return tuple(jax.random.split(key)) if self.explore_envs else (key, None)

  def explore(self, action, key):
    """The last `explore_envs` envs' actions replaced by the paper's random agent's (uniform accelerations)."""
    if not self.explore_envs:
      return action
    explorer = jnp.arange(action.shape[0]) >= action.shape[0] - self.explore_envs
    return jnp.where(explorer[:, None], jax.random.uniform(key, action.shape, minval=-1.0, maxval=1.0), action)

  def policy_view(self, enc_params, carry, env_state, w, envs):
    """The policy envs' (the first `envs`) observation of `env_state` (the state a rollout reached, its carry
    `carry`) as the next rollout's first step reads it, with this rollout's encoder parameters."""
    _, pred, _, _ = self.step(enc_params, carry, env_state)
    return self.mix(env_state.obs, pred, self.env_weights(env_state, w))[:envs]

  def update_state(self, es: EncoderState, carry, traj, key):
    """The separate update as a new EncoderState (its carry: the one the rollout ended with) and metrics."""
    params, opt_state, metrics = self.update(es, es.carry, traj, key)
    return EncoderState(params=params, opt_state=opt_state, carry=carry), metrics

  def rollout_metrics(self, traj, full_traj, w, envs) -> dict:
    # The error of the predictions the policy acted on in this rollout (before this iteration's update).
    out = {"encoder/rollout_mse": jnp.mean(traj["enc_sq_error"])}
    if self.explore_envs:  # the error on the random agent's sequences
      out["encoder/explore_mse"] = jnp.mean(full_traj["enc_sq_error"][:, envs:])
    out["encoder/mix"] = w
    return out

  def mix_weight(self, iteration):
    """w of the schedule at the start of `iteration` (0-based)."""
    lo, hi = self.cfg.online_encoder.mix
    frac = iteration / self.cfg.ppo.total_iterations
    if hi <= lo:
      return jnp.where(frac >= lo, 1.0, 0.0)
    return jnp.clip((frac - lo) / (hi - lo), 0.0, 1.0)

  # -- learning ----------------------------------------------------------------------------

  def sequence_loss(self, params, carry0, seq):
    """MSE over time-major sequences {inputs, starts, targets} [T, B, ...]; (loss, predictions)."""
    return sequence_loss(self.module, params, seq, self.grid_cells, carry=carry0)

  def policy_input(self, params, carry0, seq):
    """The joint update's encoder side on time-major sequences {inputs, starts, targets, gt_obs, mix_weight}:
    (the MSE, the observations the policy reads: the ground truth's with the predicted code mixed in)."""
    mse, pred = self.sequence_loss(params, carry0, seq)
    return mse, self.mix(seq["gt_obs"], pred, seq["mix_weight"])

  def apply_gradients(self, grads, opt_state, params):
    """One optimizer step of the encoder (its clipped Adam): (new params, new optimizer state)."""
    updates, opt_state = self.tx.update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state

  def update(self, es: EncoderState, carry0, traj, key):
    """The separate MSE update on the rollout's sequences; (params, opt_state, metrics)."""
    cfg = self.cfg
    num_envs = traj["enc_input"].shape[1]
    explore = cfg.online_encoder.explore_envs  # the last envs: the random agent's, trained on every time
    policy_envs = num_envs - explore
    n = cfg.online_encoder.envs or policy_envs
    n_mb = cfg.online_encoder.minibatches
    seq = {"inputs": traj["enc_input"], "starts": traj["start"], "targets": traj["target"]}
    grad_fn = jax.value_and_grad(lambda p, c, s: self.sequence_loss(p, c, s)[0])

    def sgd(carry, idx):
      params, opt_state = carry
      sub = jax.tree.map(lambda a: a[:, idx], seq)
      c0 = jax.tree.map(lambda a: a[idx], carry0)
      loss, grads = grad_fn(params, c0, sub)
      return self.apply_gradients(grads, opt_state, params), loss

    def epoch(carry, k):
      if not explore:
        return jax.lax.scan(sgd, carry, jax.random.permutation(k, num_envs)[:n].reshape(n_mb, n // n_mb))
      k_pick, k_order = jax.random.split(k)
      envs = jnp.concatenate([jax.random.permutation(k_pick, policy_envs)[:n], jnp.arange(policy_envs, num_envs)])
      return jax.lax.scan(sgd, carry, jax.random.permutation(k_order, envs).reshape(n_mb, (n + explore) // n_mb))

    (params, opt_state), losses = jax.lax.scan(epoch, (es.params, es.opt_state),
                                               jax.random.split(key, cfg.online_encoder.epochs))
    return params, opt_state, {"encoder/loss": jnp.mean(losses)}
