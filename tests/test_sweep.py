"""The sweep: settings x seeds in one program give each setting's own numbers, the held-out evaluation picks,
and a bad sweep file is refused before anything compiles."""

import json
import subprocess
import sys

import jax
import numpy as np
import pytest

from eden_jax import sweep
from eden_jax.ppo import checkpoint
from eden_jax.train import build_trainer

TINY = {"preset": "fast", "scene": "open_room", "modality": "grid", "num_envs": 8, "rollout_length": 8,
        "minibatch_size": 32, "epochs": 2, "iterations_per_call": 2, "checkpoint_every": 1, "max_steps": 50,
        "total_steps": 8 * 8 * 3}
SPEC = {"base": TINY, "seeds": 2, "selection_episodes": 8, "test_episodes": 8,
        "settings": [{"learning_rate": 3e-4},
                     {"learning_rate": 1e-3, "gamma": 0.95, "gae_lambda": 0.9},
                     {"learning_rate": 3e-3, "entropy_coef": 0.0, "clip_eps": 0.1, "vf_coef": 1.0, "epochs": 1}]}


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
  out = tmp_path_factory.mktemp("sweep")
  record = sweep.run_sweep(SPEC, out, log=lambda *_: None)
  return out, record


def _group_state(out, g, settings):
  cfg = json.loads((out / f"group{g}" / "config.json").read_text())
  from eden_jax.ppo.config import TrainConfig

  gcfg = TrainConfig.from_json(json.dumps(cfg))
  trainer = build_trainer(gcfg)
  seeds = [settings[0].cfg.ppo.seed + k for _ in range(gcfg.ppo.num_seeds // 2) for k in range(2)]
  return checkpoint.restore(checkpoint.manager(out / f"group{g}"), trainer.abstract_seeds(seeds))[1]


def test_sweep_gives_each_setting_its_own_numbers(swept):
  out, record = swept
  settings = sweep.settings_of(SPEC)
  groups = sweep.groups_of(settings)
  assert [[s.index for s in g] for g in groups] == [[0, 1], [2]]  # epochs changes the program
  assert record["complete"] and len(record["settings"]) == 3
  for g, group in enumerate(groups):
    state = _group_state(out, g, settings)
    for j, s in enumerate(group):
      # The setting trained alone, as `train --num-seeds 2` would.
      trainer = build_trainer(s.cfg)
      alone = trainer.init_seeds(s.cfg.ppo.seeds)
      alone, metrics = trainer.run(alone, s.cfg.ppo.total_iterations)
      mine = jax.tree.map(lambda x: x[2 * j:2 * j + 2], state.params)
      for a, b in zip(jax.tree.leaves(alone.params), jax.tree.leaves(mine)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-6, rtol=0)
      # ... and its training curve's last point is that run's success over the last call's iterations
      row = record["settings"][s.index]
      w = np.asarray(metrics["train/episodes"])[-1:]  # iterations_per_call 2 over 3 iterations: the last call has 1
      v = np.asarray(metrics["train/success_rate"])[-1:]
      for k in range(2):
        want = float((v[:, k] * w[:, k]).sum() / w[:, k].sum()) if w[:, k].sum() else None
        got = row["curves"]["success_rate"][-1][k]
        assert (got is None and want is None) or abs(got - want) < 1e-4  # the record keeps 4 decimals
      assert row["hparams"]["learning_rate"] == s.cfg.ppo.learning_rate


def test_best_setting_is_the_held_out_selections(swept):
  _, record = swept
  rows = record["settings"]
  means = [(r["selection"]["success_rate_mean"], r["selection"]["mean_reward_mean"]) for r in rows]
  assert record["best"]["index"] == max(range(3), key=lambda i: means[i])
  # Training success is not read: a setting best in training but worst on the held-out starts is not picked.
  fake = [{"selection": {"success_rate_mean": 0.2, "mean_reward_mean": 0.0}, "final_train_success_mean": 1.0},
          {"selection": {"success_rate_mean": 0.9, "mean_reward_mean": -1.0}, "final_train_success_mean": 0.0},
          {"selection": {"success_rate_mean": 0.9, "mean_reward_mean": -0.5}, "final_train_success_mean": 0.0}]
  assert sweep.pick_best(fake) == 2


def test_a_sweep_resumes_and_refuses_another_spec(swept, tmp_path):
  out, record = swept
  again = sweep.run_sweep(SPEC, out, log=lambda *_: None)  # everything is checkpointed at its end: no training
  assert again["best"] == record["best"]
  # The wall time is every call's, the first call's kept.
  assert again["calls_wall_seconds"][:1] == record["calls_wall_seconds"] and len(again["calls_wall_seconds"]) == 2
  assert again["wall_seconds"] == pytest.approx(sum(again["calls_wall_seconds"]))
  assert again["wall_seconds"] > record["wall_seconds"]
  assert [r["test"]["success_rate_mean"] for r in again["settings"]] == \
      [r["test"]["success_rate_mean"] for r in record["settings"]]
  other = {**SPEC, "seeds": 3}
  with pytest.raises(sweep.SweepError, match="another sweep"):
    sweep.run_sweep(other, out, log=lambda *_: None)


BAD = [
    ({**SPEC, "grid": {"learnig_rate": [1e-3]}}, "unknown field"),
    ({**SPEC, "grid": {"learning_rate": [-1e-3]}}, "learning-rate must be positive, got -0.001"),
    ({**SPEC, "settings": [{"gamma": 0.0}]}, "gamma must lie in (0, 1]"),
    ({**SPEC, "settings": [{"gamma": 1.5}]}, "gamma must lie in (0, 1]"),
    ({**SPEC, "seeds": 0}, "seeds must be a positive integer"),
    ({**SPEC, "sweeps": 3}, "unknown sweep key"),
    ({**SPEC, "grid": {"entropy_coef": [0.01, -0.5]}}, "entropy-coef must be >= 0, got -0.5"),
    ({**SPEC, "settings": [{"learning_rate": "fast"}]}, "learning-rate must be a number, got 'fast'"),
    ({**SPEC, "base": {**TINY, "minibatch_size": 30}}, "does not divide"),
]


@pytest.mark.parametrize("spec,message", BAD)
def test_bad_sweep_files_are_named_errors_before_compiling(spec, message, tmp_path, monkeypatch, capsys):
  path = tmp_path / "sweep.json"
  path.write_text(json.dumps(spec))

  def never(*a, **k):
    raise AssertionError("compiled")

  monkeypatch.setattr(sweep, "_train_group", never)
  assert sweep.main([str(path), "--out", str(tmp_path / "out")]) == 2
  err = capsys.readouterr().err
  assert message in err and "Traceback" not in err
  assert not (tmp_path / "out").exists()


def test_bad_sweep_file_exits_2_from_the_command_line(tmp_path):
  path = tmp_path / "sweep.json"
  path.write_text(json.dumps({**SPEC, "grid": {"gamma": [0.99, 2.0]}}))
  out = subprocess.run([sys.executable, "-m", "eden_jax.sweep", str(path)], capture_output=True, text=True)
  assert out.returncode == 2 and "gamma must lie in (0, 1]" in out.stderr and "Traceback" not in out.stderr
