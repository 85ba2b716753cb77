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


# 64 envs x 64 steps, 16 envs per minibatch, at a learning rate of 1e-3: 40 iterations (164 k steps) of two seeds in
# one program. A fixed budget and the mean of the two seeds: XLA:CPU's rounding differs by instruction set and
# moves a run as another seed would, which a mean over seeds and a wide margin absorb (on the 2-core AMD EPYC:
# return -4.1 -> -0.75, success 97 %). Iterations 6-10 are the start: the first ones count only the episodes short
# enough to end in them, successes by construction. Its own process at -O3 (conftest.o3_env): the test is bound by
# training, which the suite's -O0 slows about 2x (83 -> 175 s).
_LEARNING = """
import json
import numpy as np
from eden_jax.envs import make_env
from eden_jax.ppo.config import preset, validate
from eden_jax.ppo.training import Trainer

cfg = preset("fast", "cpu", scene="open_room", policy="recurrent", num_seeds=2, learning_rate=1e-3)
validate(cfg)
tr = Trainer(make_env("open_room"), cfg)
ts = tr.init_seeds([0, 1])
calls = []
for _ in range(4):
  ts, m = tr.run(ts, 10)
  calls.append((np.asarray(m["train/episode_return"]), np.asarray(m["train/success_rate"])))  # [10, seeds]
print("RESULT" + json.dumps({"start": float(calls[0][0][5:].mean()), "end": float(calls[-1][0][5:].mean()),
                             "success": float(calls[-1][1][5:].mean()),
                             "carry_h": list(ts.policy_carry[0][1].shape)}))
"""


def test_a_tiny_recurrent_run_raises_the_return():
  import json
  import subprocess
  import sys

  from conftest import o3_env

  proc = subprocess.run([sys.executable, "-c", _LEARNING], capture_output=True, text=True, env=o3_env(),
                        timeout=900)
  assert proc.returncode == 0, proc.stderr[-3000:]
  (line,) = [l for l in proc.stdout.splitlines() if l.startswith("RESULT")]
  r = json.loads(line.removeprefix("RESULT"))
  assert r["end"] > r["start"] + 2.0, r
  assert r["success"] > 0.8, r
  assert r["carry_h"] == [2, 64, 128]  # per seed, per env: the actor's h


def test_recurrent_cli_trains_evaluates_and_names_bad_settings(tmp_path, capsys):
  import json

  from eden_jax import train

  run = tmp_path / "r"
  args = ["--policy", "recurrent", "--run-dir", str(run), "--num-envs", "8", "--rollout-length", "8",
          "--minibatch-size", "32", "--iterations-per-call", "2", "--eval-episodes", "8", "--max-steps", "30"]
  assert train.main(args + ["--total-steps", "256"]) == 0
  rec = json.loads((run / "eval.json").read_text())
  assert rec["per_seed"][0]["episodes"] == 8
  rows = [json.loads(l) for l in (run / "metrics.jsonl").read_text().splitlines() if l]
  assert max(r["step"] for r in rows) == 256  # (a resume's exactness: tests/test_exact_resume.py)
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


def test_the_unroll_of_the_lstm_scan_changes_no_number(monkeypatch):
  # recurrent.SCAN_UNROLL picks the scan's unroll by platform (16 on a GPU): the same outputs for any value,
  # a sequence length that is not a multiple of it included.
  from eden_jax.networks import recurrent

  net = RecurrentActorCritic(2)
  T, B = 13, 3
  x = jax.random.normal(jax.random.PRNGKey(3), (T, B, 9))
  start = (jax.random.uniform(jax.random.PRNGKey(4), (T, B)) < 0.2).astype(jnp.float32)
  params = net.init(jax.random.PRNGKey(5), initial_carry(B), x[:1], start[:1])
  outs = {}
  for u in (1, 5):
    monkeypatch.setitem(recurrent.SCAN_UNROLL, jax.default_backend(), u)
    assert recurrent.scan_unroll() == u
    outs[u] = net.apply(params, initial_carry(B), x, start)
  for a, b in zip(jax.tree.leaves(outs[1]), jax.tree.leaves(outs[5])):
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=1e-7)
