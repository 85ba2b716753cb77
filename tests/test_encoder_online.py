"""The online encoder inside the PPO iteration: it learns, resumes, and takes the RL gradient when asked."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from eden_jax import train
from eden_jax.encoder.online import ENCODER_SENSORS
from eden_jax.envs import make_env
from eden_jax.ppo.config import preset
from eden_jax.ppo.training import Trainer

SMALL = dict(num_envs=16, rollout_length=16, minibatch_size=64, max_steps=60, encoder="online")


def _trainer(**kw):
  cfg = preset("fast", "cpu", **{**SMALL, **kw})
  env = make_env("open_room", max_steps=cfg.env.max_steps, extra_sensors=ENCODER_SENSORS)
  return Trainer(env, cfg)


@pytest.fixture(scope="module")
def online_trainer():
  return _trainer(total_steps=16 * 16 * 40, encoder_epochs=4, encoder_learning_rate=3e-3, encoder_mix=(0.0, 0.0))


def _close(a, b, atol=0.0):
  return all(np.allclose(np.asarray(x), np.asarray(y), atol=atol, rtol=0) for x, y in
             zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def test_online_encoder_loss_falls_on_a_tiny_run(online_trainer):
  ts = online_trainer.init_seeds([0])
  ts, m = online_trainer.run(ts, 40)
  mse = np.asarray(m["encoder/rollout_mse"])[:, 0]
  assert np.all(np.asarray(m["encoder/mix"]) == 1.0)  # the policy read only the prediction
  assert mse[-5:].mean() < 0.8 * mse[:3].mean(), mse


def test_values_bootstrap_from_the_code_the_policy_read_next(online_trainer):
  # With the prediction in the observation, V(next state) must read the prediction made at that state (the
  # next step's observation, or for the last step the next rollout's first), not the env's terminal
  # observation with the prediction of the state left. Reference: the stored observations of this rollout
  # and the next one, valued by the critic directly.
  tr = online_trainer
  roll = jax.jit(lambda s: tr._rollout(s, jax.random.PRNGKey(7), jnp.ones(())))
  ts = tr.init(jax.random.PRNGKey(6))
  trajs = []
  for _ in range(5):  # 80 steps: the episodes of 60 steps end inside the 4th rollout
    env_state, _, (enc_carry, pol_carry), traj = roll(ts)
    trajs.append((ts, env_state, enc_carry, pol_carry, traj))
    ts = ts.replace(env_state=env_state, encoder=ts.encoder.replace(carry=enc_carry))
  ts, env_state, enc_carry, _, traj = trajs[3]
  following_obs = trajs[4][4]["obs"][0]  # what the policy read at the state this rollout reached
  done = np.asarray(traj["done"]) > 0
  assert done.any() and not done.all()
  norm = lambda o: tr.normalize(ts.normalizer, o)
  value = lambda o: np.asarray(tr._values(ts.params, norm(o)))
  next_obs = jnp.concatenate([traj["obs"][1:], following_obs[None]])
  expected = np.where(done, value(traj["terminal_obs"]), value(next_obs))
  obs_n = norm(traj["obs"])
  last_obs = tr.code.policy_view(ts.encoder.params, enc_carry, env_state, jnp.ones(()), tr.cfg.ppo.num_envs)
  values, next_values = tr._bootstrap_values(ts, ts.normalizer, obs_n, env_state, traj, last_obs)
  np.testing.assert_allclose(np.asarray(values), value(traj["obs"]), atol=1e-5)
  np.testing.assert_allclose(np.asarray(next_values), expected, atol=1e-5)
  # The env's terminal observation of a running episode has the ground truth's pose but the prediction of
  # the step before: a different code, so a different value (what the old bootstrap read).
  assert np.abs(value(traj["terminal_obs"]) - value(next_obs))[~done].mean() > 1e-4


def test_rl_gradient_reaches_the_encoder_only_through_what_the_policy_reads():
  # A negligible MSE weight isolates the PPO gradient: it moves the encoder when the policy reads
  # the prediction (w = 1), and not at all when it reads the ground truth (w = 0).
  moved = {}
  for name, mix in (("reads prediction", (0.0, 0.0)), ("reads ground truth", (1.0, 1.0))):
    tr = _trainer(total_steps=16 * 16 * 4, encoder_rl_grad=True, encoder_loss_coef=1e-12, encoder_mix=mix)
    ts = tr.init_seeds([2])
    new, m = tr.run(jax.tree.map(jnp.copy, ts), 1)  # run donates its input
    delta = max(float(np.max(np.abs(np.asarray(a) - np.asarray(b))))
                for a, b in zip(jax.tree.leaves(new.encoder.params), jax.tree.leaves(ts.encoder.params)))
    moved[name] = delta
  assert moved["reads prediction"] > 1e-4, moved
  assert moved["reads ground truth"] < 1e-6, moved


def test_anneal_lr_moves_policy_and_encoder_until_total_steps_and_not_after():
  tr = _trainer(total_steps=16 * 16 * 3, anneal_lr=True, encoder_mix=(0.0, 0.0))  # 3 iterations
  ts = tr.init_seeds([3])
  moved = []
  for _ in range(4):  # the 4th iteration lies past total-steps: both step sizes are 0 there
    before = jax.tree.map(np.asarray, (ts.params, ts.encoder.params))
    ts, _ = tr.run(ts, 1)
    after = jax.tree.map(np.asarray, (ts.params, ts.encoder.params))
    moved.append([max(float(np.max(np.abs(a - b))) for a, b in zip(jax.tree.leaves(x), jax.tree.leaves(y)))
                  for x, y in zip(after, before)])
  assert all(m > 1e-4 for row in moved[:2] for m in row), moved
  assert all(0 < b < a for a, b in zip(moved[0], moved[2])), moved  # smaller steps as the step size decays
  assert max(moved[3]) < 1e-8, moved  # zero but for XLA's rounding of p + 0 * u


def test_explorer_envs_follow_the_random_agent_and_stay_out_of_ppo():
  tr = _trainer(encoder_explore_envs=8, total_steps=16 * 16 * 4, encoder_mix=(0.0, 0.0))  # envs 16..23 explore
  step = jax.jit(tr.iteration)
  ts = tr.init(jax.random.PRNGKey(4))
  assert ts.env_state.obs.shape[0] == 24 and ts.encoder.carry[0].shape[0] == 24
  new, m = step(ts)
  assert np.isfinite(float(m["encoder/explore_mse"]))
  # The explorers' moves do not depend on the policy: other policy weights, the same explorer states.
  other, _ = step(ts.replace(params=jax.tree.map(lambda p: p * 1.5 + 0.1, ts.params)))
  obs, obs_other = np.asarray(new.env_state.obs), np.asarray(other.env_state.obs)
  np.testing.assert_array_equal(obs[16:], obs_other[16:])
  assert not np.array_equal(obs[:16], obs_other[:16])
  # PPO does not read the explorers' transitions; the encoder does: other explorer states, the same
  # policy update and a different encoder update.
  fresh = jax.vmap(tr.env.reset)(jax.random.split(jax.random.PRNGKey(99), 24))
  swapped, _ = step(ts.replace(env_state=jax.tree.map(lambda a, b: a.at[16:].set(b[16:]), ts.env_state, fresh)))
  assert _close(swapped.params, new.params) and _close(swapped.normalizer, new.normalizer)
  assert not _close(swapped.encoder.params, new.encoder.params)


def test_episode_mode_reads_one_code_or_the_other_for_a_whole_episode():
  tr = _trainer(encoder_mix_mode="episode", encoder_rl_grad=True, total_steps=16 * 16 * 4, encoder_mix=(0.0, 1.0))
  env = tr.env
  states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(5), 4000))
  weights = {w: np.asarray(tr.online.env_weights(states, w)) for w in (0.0, 0.3, 0.7, 1.0)}
  for w, x in weights.items():
    assert set(np.unique(x)) <= {0.0, 1.0}
    assert abs(x.mean() - w) < 0.03, (w, x.mean())  # a share w of the episodes (binomial sd ~0.007)
  assert np.all(weights[0.7] >= weights[0.3])  # as w grows, episodes only switch to the prediction
  # The same episode keeps its draw while it runs (its start pose stays).
  later = jax.jit(jax.vmap(env.step))(states, jnp.zeros((4000, 2)))
  running = np.asarray(later.done) == 0
  np.testing.assert_array_equal(np.asarray(tr.online.env_weights(later, 0.3))[running], weights[0.3][running])
  # What the policy reads: exactly the ground truth or exactly the prediction, the rest of obs untouched.
  obs, c = states.obs, tr.online.code_size
  pred = jnp.full((4000, c), 0.5)
  mixed = np.asarray(tr.online.mix(obs, pred, weights[0.3]))
  reads = weights[0.3] == 1.0
  np.testing.assert_array_equal(mixed[reads, :c], 0.5)
  np.testing.assert_array_equal(mixed[~reads, :c], np.asarray(obs)[~reads, :c])
  np.testing.assert_array_equal(mixed[:, c:], np.asarray(obs)[:, c:])
  # The trainer runs in this mode, the RL gradient's update recomputing the same per-episode reads.
  ts, m = tr.run(tr.init_seeds([0]), 2)
  assert np.all(np.isfinite(np.asarray(m["loss/total"])))


@pytest.mark.parametrize("args, message", [
    (["--encoder", "online", "--modality", "position"], "needs modality grid"),
    (["--encoder", "offline"], "unknown encoder mode"),
    (["--encoder", "online", "--encoder-mix", "0.5", "0.2"], "encoder-mix"),
    (["--encoder", "online", "--encoder-mix-mode", "sometimes"], "unknown encoder-mix-mode"),
    (["--encoder", "online", "--encoder-envs", "10", "--encoder-minibatches", "3", "--num-envs", "16"],
     "does not divide"),
    (["--encoder", "online", "--encoder-rl-grad", "--rollout-length", "48", "--minibatch-size", "1024"],
     "whole env sequences"),
    (["--encoder", "online", "--encoder-init", "/nonexistent/encoder"], "not a folder"),
    (["--encoder", "online", "--encoder-explore-envs", "-1"], "encoder-explore-envs must be"),
    (["--encoder", "online", "--encoder-explore-envs", "4", "--encoder-rl-grad"], "separate encoder update"),
])
def test_bad_encoder_options_fail_before_compiling(args, message, capsys, tmp_path):
  assert train.main(["--run-dir", str(tmp_path / "r"), *args]) == 2
  assert message in capsys.readouterr().err
  assert not (tmp_path / "r").exists()


def test_the_online_encoder_reads_the_code_through_the_ground_truths_interface():
  """The PPO loop reads the policy's code through `GroundTruthCode`'s interface only, so the online encoder must
  implement every part of it with the same parameters."""
  import inspect

  from eden_jax.encoder.online import GroundTruthCode, OnlineEncoder

  names = [n for n in vars(GroundTruthCode) if not n.startswith("_")]
  assert {"read", "terminal", "policy_view", "update_state", "explore", "joint", "stale_terminal_code"} <= set(names)
  for n in names:
    ours = getattr(GroundTruthCode, n)
    if callable(ours):
      theirs = getattr(OnlineEncoder, n)
      assert list(inspect.signature(ours).parameters) == list(inspect.signature(theirs).parameters), n
    else:  # a flag or count: a class attribute, or set per config in __init__
      assert n in vars(OnlineEncoder) or f"self.{n} = " in inspect.getsource(OnlineEncoder.__init__), n
  assert OnlineEncoder.stale_terminal_code and not GroundTruthCode.stale_terminal_code
