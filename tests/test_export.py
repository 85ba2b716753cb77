"""Export to ONNX and the JAX-free controller: the exported policy acts as the JAX one on 1,000 recorded steps, the
controller runs with jax, flax and mujoco blocked, and bad sensors or runs are named errors."""

import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import eden_jax
from eden_jax import export
from eden_jax.deploy import Controller, ControllerError


@pytest.fixture(scope="module")
def exported(tiny_run, tmp_path_factory):
  out = tmp_path_factory.mktemp("export") / "out"
  assert export.main([str(tiny_run), "--out", str(out), "--check", "100"]) == 0  # the CLI checks its own export
  return out


@pytest.fixture(scope="module")
def recorded(tiny_run):
  """1,000 steps of the run's deterministic JAX policy in its env: poses, velocity readings, actions, velocities."""
  run = eden_jax.load_run(tiny_run)
  env, act = run.env, run.policy()
  step, state = jax.jit(env.step), jax.jit(env.reset)(jax.random.PRNGKey(5))
  rows = []
  for _ in range(1000):
    a = act(state.obs)
    rows.append((np.asarray(state.info["pose"]), np.asarray(state.info["measured_velocity"]), np.asarray(a),
                 int(state.info["steps"])))
    state = step(state, a)
  return rows, env.unwrapped


def test_the_exported_policy_acts_as_the_jax_policy_on_1000_recorded_steps(exported, recorded):
  ctl = Controller(exported)
  rows, inner = recorded
  limits = np.array([inner.config.v_max, inner.config.w_max])  # open_room: m and rad a MiniWorld step (1 s)
  worst = 0.0
  for pose, vel, a, steps in rows:
    if steps == 0:
      ctl.reset()
    got = ctl.action({"pose": pose, "velocity": vel * limits})
    worst = max(worst, float(np.abs(got - a).max()))
  assert worst <= 1e-5, worst
  card = json.loads((exported / "model_card.json").read_text())
  assert [p["name"] for p in card["observation"]] == ["grid", "head_direction", "velocity"]
  assert card["motion"] == {"beta": [0.5, 0.5], "v_max_m_per_s": 0.5, "w_max_rad_per_s": pytest.approx(np.pi / 4),
                            "control_period_s": 1.0}
  assert card["env_steps_per_seed"] == 256 and card["test_success_rate"] is not None
  assert card["parity"]["steps"] == 100 and card["parity"]["max_abs_action_difference"] <= 1e-5


def test_the_controller_applies_the_papers_motion_scheme(exported, recorded):
  ctl = Controller(exported)
  (pose, vel, _, _), limits = recorded[0][0], np.array([0.5, np.pi / 4])
  a = ctl.action({"pose": pose, "velocity": vel * limits})
  ctl.reset()
  v, w = ctl.step({"pose": pose, "velocity": vel * limits})  # from rest: v = clip(0 + 0.5 a) times the limits
  np.testing.assert_allclose([v, w], np.clip(0.5 * a, -1, 1) * limits, rtol=1e-6)


def test_the_controller_runs_with_jax_flax_and_mujoco_blocked(exported, recorded):
  pose, vel, a, _ = recorded[0][3]
  script = f"""
import sys
class Block:
  def find_spec(self, name, path=None, target=None):
    if name.split('.')[0] in ('jax', 'jaxlib', 'flax', 'mujoco', 'optax', 'brax', 'orbax'):
      raise ImportError('blocked: ' + name)
sys.meta_path.insert(0, Block())
from eden_jax.deploy import Controller
ctl = Controller({str(exported)!r})
print(ctl.action({{'pose': {pose.tolist()}, 'velocity': {(vel * [0.5, np.pi / 4]).tolist()}}}).tolist())
"""
  out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
  assert out.returncode == 0, out.stderr
  np.testing.assert_allclose(json.loads(out.stdout.strip().splitlines()[-1]), a, atol=1e-5)


def test_bad_sensors_and_runs_are_named_errors(exported, tmp_path, capsys):
  ctl = Controller(exported)
  pose = [1.0, 1.0, 0.0]
  with pytest.raises(ControllerError, match="no 'pose'"):
    ctl.step({"velocity": [0.0, 0.0]})
  with pytest.raises(ControllerError, match=r"'velocity'\] must have shape \(2,\)"):
    ctl.step({"pose": pose, "velocity": [0.0]})
  with pytest.raises(ControllerError, match="non-finite"):
    ctl.step({"pose": [np.nan, 1.0, 0.0], "velocity": [0.0, 0.0]})
  with pytest.raises(ControllerError, match="model_card.json"):
    Controller(tmp_path)
  with pytest.raises(export.ExportError, match="config.json"):
    export.export_run(tmp_path / "nothing")
  assert export.main([str(tmp_path / "nothing")]) == 2
  assert "error:" in capsys.readouterr().err


def test_the_recurrent_policys_one_step_equals_its_scan_of_one_step():
  from eden_jax.networks import recurrent as rn

  net = rn.RecurrentActorCritic(action_size=2)
  obs = jax.random.normal(jax.random.PRNGKey(1), (3, 10))
  carry = jax.tree.map(lambda x: x + 0.3, rn.initial_carry(3))
  start = jnp.array([0.0, 1.0, 0.0])
  params = net.init(jax.random.PRNGKey(0), carry, obs[None], start[None])
  want = rn.step(net, params, carry, obs, start)  # the scan the trainer runs, over a sequence of one
  got = net.apply(params, carry, obs, start, method=rn.RecurrentActorCritic.one_step)
  for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want), strict=True):
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-6)
  assert not np.allclose(np.asarray(got[0][0][0][1]), np.asarray(carry[0][0][1]))  # the carry moved


def test_the_clis_keep_compiled_programs_in_a_persistent_cache_unless_told_not_to(tiny_run, tmp_path):
  import os

  import shutil

  shutil.copytree(tiny_run, tmp_path / "run")  # evaluate writes into the run
  env = {**os.environ, "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0"}  # cache even the quickest compile
  run = lambda *flags: subprocess.run([sys.executable, "-m", "eden_jax.evaluate", str(tmp_path / "run"),
                                       "--episodes", "4",
                                       "--name", "cache_check", *flags], capture_output=True, text=True, env=env,
                                      timeout=600)
  cache = tmp_path / "cache"
  out = run("--compile-cache", str(cache))
  assert out.returncode == 0, out.stderr[-2000:]
  assert len(list(cache.iterdir())) > 0
  env["JAX_COMPILATION_CACHE_DIR"] = str(tmp_path / "from_env")  # --no-compile-cache wins over the variable too
  out = run("--no-compile-cache")
  assert out.returncode == 0, out.stderr[-2000:]
  assert not (tmp_path / "from_env").exists() or not any((tmp_path / "from_env").iterdir())


def test_the_controller_drives_the_same_episodes_to_the_same_ends_as_the_jax_policy(tiny_run, exported):
  rec = export.closed_loop(tiny_run, exported, episodes=6)
  assert rec["episodes"] == 6 and rec["controller_success_rate"] == rec["jax_success_rate"]
  lo, hi = rec["jax_success_ci95"]
  assert 0.0 <= lo <= rec["jax_success_rate"] <= hi <= 1.0 and rec["within_interval"]
  assert json.loads((exported / "model_card.json").read_text())["closed_loop"] == rec
