"""Exact resume for every policy family and mode: K iterations, a checkpoint, a fresh trainer built from the
stored config that restores it (what `train --resume` does), K more: the same state, bit for bit, as 2K
iterations in one go (two calls of K, as `train` runs them). The MLP's CLI path is checked in
test_ppo_training.py; here the families whose state holds more than the MLP's: the LSTM carries, the image
CNN's parameters, MJX's physics state, the online encoder's parameters, optimizer and carry."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from eden_jax.ppo import checkpoint
from eden_jax.ppo.build import build_trainer
from eden_jax.ppo.config import load_run_config, preset

K = 2
TINY = dict(scene="open_room", num_envs=8, rollout_length=8, minibatch_size=32, max_steps=30, iterations_per_call=K)
FAMILIES = {
    "recurrent": dict(policy="recurrent"),
    "image": dict(modality="image", image_size=36),
    "physics": dict(physics=True, num_envs=4, minibatch_size=16, max_steps=20),
    "online_encoder": dict(encoder="online", encoder_epochs=2),
}


@pytest.mark.parametrize("family", list(FAMILIES))
def test_k_iterations_a_resume_and_k_more_equal_2k_in_one_go(family, tmp_path):
  cfg = preset("fast", "cpu", **{**TINY, **FAMILIES[family]}, run_dir=str(tmp_path))
  tr = build_trainer(cfg)
  start = tr.init_seeds(cfg.ppo.seeds)
  again = jax.tree.map(jnp.copy, start)  # `run` donates its input
  straight, _ = tr.run(tr.run(start, K)[0], K)
  half, _ = tr.run(again, K)
  (tmp_path / "config.json").write_text(cfg.to_json() + "\n")
  checkpoint.save(checkpoint.manager(tmp_path), K * cfg.ppo.batch_size, half, cfg)
  del half
  fresh = build_trainer(load_run_config(tmp_path))  # as a resume: the config from disk, a template of shapes
  step, restored = checkpoint.restore(checkpoint.manager(tmp_path), fresh.abstract_seeds(cfg.ppo.seeds))
  assert step == K * cfg.ppo.batch_size
  resumed, _ = fresh.run(restored, K)
  paths = [jax.tree_util.keystr(p) for p, _ in jax.tree_util.tree_flatten_with_path(straight)[0]]
  a, b = jax.tree.leaves(straight), jax.tree.leaves(resumed)
  assert len(a) == len(b) == len(paths)
  differ = [p for p, x, y in zip(paths, a, b) if not np.array_equal(np.asarray(x), np.asarray(y))]
  assert not differ, differ[:5]
  assert int(np.asarray(resumed.iteration)[0]) == 2 * K
  # The state a family adds is in the comparison (not an empty tree).
  extra = {"recurrent": "policy_carry", "online_encoder": "encoder", "image": "params", "physics": "env_state"}
  assert any(extra[family] in p for p in paths)
