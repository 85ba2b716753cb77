"""The recurrent (Gazebo-tier) policy: its network, its carry, and PPO over whole sequences."""

import jax
import jax.numpy as jnp
import numpy as np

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


def test_a_tiny_recurrent_run_raises_the_return():
  from eden_jax.envs import make_env
  from eden_jax.ppo.config import preset, validate
  from eden_jax.ppo.training import Trainer

  cfg = preset("fast", "cpu", scene="open_room", policy="recurrent")  # 64 envs x 64 steps, 16 envs per minibatch
  validate(cfg)
  tr = Trainer(make_env("open_room"), cfg)
  ts = tr.init_seeds([0])
  # Up to 8 x 10 iterations x 4,096 steps = 328k steps, stopping once the return has risen by 2 and 80 % of
  # episodes succeed. The step at which it learns depends on the CPU model (XLA:CPU's float rounding differs by
  # instruction set): an Intel Xeon got there after 50 iterations (-2.9 -> -0.17, success 99.7 %), CI's CPU had
  # only -2.4 -> -1.2 by then.
  returns, success = [], 0.0
  for _ in range(8):
    ts, m = tr.run(ts, 10)
    returns.append(float(np.mean(np.asarray(m["train/episode_return"]))))
    success = float(np.asarray(m["train/success_rate"]).mean())
    if returns[-1] > returns[0] + 2.0 and success > 0.8:
      break
  assert returns[-1] > returns[0] + 2.0, returns
  assert success > 0.8, (success, returns)
  assert ts.policy_carry[0][1].shape == (1, 64, 128)  # per seed, per env: the actor's h


def test_recurrent_cli_trains_evaluates_and_names_bad_settings(tmp_path, capsys):
  import json

  from eden_jax import train

  run = tmp_path / "r"
  args = ["--policy", "recurrent", "--run-dir", str(run), "--num-envs", "8", "--rollout-length", "8",
          "--minibatch-size", "32", "--iterations-per-call", "2", "--eval-episodes", "8", "--max-steps", "30"]
  assert train.main(args + ["--total-steps", "256"]) == 0
  rec = json.loads((run / "eval.json").read_text())
  assert rec["per_seed"][0]["episodes"] == 8
  assert train.main(["--resume", str(run), "--total-steps", "512"]) == 0  # resume restores the policy carry
  rows = [json.loads(l) for l in (run / "metrics.jsonl").read_text().splitlines() if l]
  assert max(r["step"] for r in rows) == 512
  assert train.main(["--policy", "recurrent", "--rollout-length", "8", "--minibatch-size", "4",
                     "--run-dir", str(tmp_path / "b")]) == 2
  assert "whole env sequences" in capsys.readouterr().err
  assert train.main(["--policy", "lstm", "--run-dir", str(tmp_path / "c")]) == 2
  from eden_jax.ppo.config import preset

  assert preset("paper", policy="recurrent").ppo.rollout_length == 512
  # The budget preset: the offices' 1 M steps are 245 iterations of 16 x 256 (the fast GPU preset's: 8).
  b = preset("budget", "gpu", scene="office_open")
  assert -(-1_000_000 // b.ppo.batch_size) == 245 and b.ppo.epochs == 10 and b.env.physics and b.env.lidar
  assert b.ppo.gamma == 0.995 and preset("paper", scene="office_open").ppo.gamma == 0.99  # the paper's stays 0.99
