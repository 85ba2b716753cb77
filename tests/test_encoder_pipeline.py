"""The sequential encoder pipeline: sub-sequence sampling, encoder folders and their errors, the CLI, analysis."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from eden_jax import train
from eden_jax.analysis.encoder_report import darken, heading_error, step_in_episode, steps_since_landmark
from eden_jax.analysis.rate_maps import rate_maps
import eden_jax
from eden_jax import encoder_cli as cli
from eden_jax import encoder_pipeline as pipeline
from eden_jax.encoder.store import EncoderCheckpointError, load_encoder, save_encoder
from eden_jax.encoder.supervised import sample_batch
from eden_jax.networks.grid_encoder import GAZEBO_ENCODER, MINIWORLD_ENCODER, init_encoder


def test_subsequences_are_slices_of_their_windows_starting_from_h0():
  n, t = 5, 30
  data = {"inputs": jnp.arange(n * t * 2, dtype=jnp.float32).reshape(n, t, 2),
          "targets": jnp.arange(n * t * 3, dtype=jnp.float32).reshape(n, t, 3),
          "starts": jnp.zeros((n, t), jnp.uint8).at[:, 0].set(1).at[:, 17].set(1)}
  seq = sample_batch(jax.random.PRNGKey(0), data, batch=64, min_length=4, max_length=12)
  x, mask, st = np.asarray(seq["inputs"]), np.asarray(seq["mask"]), np.asarray(seq["starts"])
  lengths = mask.sum(0).astype(int)
  assert lengths.min() >= 4 and lengths.max() <= 12 and len(set(lengths)) > 3  # lengths vary
  for b in range(64):
    flat = int(x[0, b, 0]) // 2  # window * t + offset
    w, off = divmod(flat, t)
    L = lengths[b]
    assert off + L <= t
    np.testing.assert_array_equal(x[:L, b], np.asarray(data["inputs"])[w, off:off + L])
    np.testing.assert_array_equal(np.asarray(seq["targets"])[:L, b], np.asarray(data["targets"])[w, off:off + L])
    assert st[0, b] == 1  # the carry starts from h0 of the sub-sequence's first step
    expect = [1.0 if (off + i == 17) else 0.0 for i in range(1, L)]
    np.testing.assert_array_equal(st[1:L, b], expect)  # ... and restarts where an episode starts inside it


def test_encoder_folders_round_trip_and_name_what_is_wrong(tmp_path):
  _, params = init_encoder(jax.random.PRNGKey(0), MINIWORLD_ENCODER, 40)
  good = save_encoder(tmp_path / "good", params, MINIWORLD_ENCODER, 40, "open_room")
  module, loaded, record = load_encoder(good, 40, 74)
  assert module.cfg == MINIWORLD_ENCODER and record["scene"] == "open_room"
  assert all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(params), jax.tree.leaves(loaded)))

  with pytest.raises(EncoderCheckpointError, match="takes 40 inputs, but this env gives 46"):
    load_encoder(good, 46, 74)
  with pytest.raises(EncoderCheckpointError, match="expected a folder"):
    load_encoder(tmp_path / "nothing")
  # A parameter of the wrong shape: the stored arrays are not those of the architecture described.
  wrong = save_encoder(tmp_path / "wrong", params, MINIWORLD_ENCODER, 40, "open_room")
  rec = json.loads((wrong / "encoder.json").read_text())
  rec["config"]["hidden_in"] = [64, 128]
  (wrong / "encoder.json").write_text(json.dumps(rec))
  with pytest.raises(EncoderCheckpointError, match=r"wrong: parameter params/in_0/bias has shape \(128,\), the "
                     r"architecture in encoder.json needs \(64,\); params/in_0/kernel has shape \(40, 128\)"):
    load_encoder(wrong)
  # Another architecture's parameters altogether.
  _, gz = init_encoder(jax.random.PRNGKey(0), GAZEBO_ENCODER, 40)
  other = save_encoder(tmp_path / "other", gz, GAZEBO_ENCODER, 40, "open_room")
  rec = json.loads((other / "encoder.json").read_text())
  rec["config"] = json.loads((wrong / "encoder.json").read_text())["config"] | {"hidden_in": [128, 128]}
  (other / "encoder.json").write_text(json.dumps(rec))
  with pytest.raises(EncoderCheckpointError, match="does not match the architecture"):
    load_encoder(other)
  (tmp_path / "good" / "params.npz").write_bytes(b"PK\x03\x04 truncated")
  with pytest.raises(EncoderCheckpointError, match="truncated"):
    load_encoder(good)


def test_training_refuses_an_encoder_init_of_the_wrong_shape(tmp_path, capsys):
  _, params = init_encoder(jax.random.PRNGKey(0), MINIWORLD_ENCODER, 30)
  enc = save_encoder(tmp_path / "enc30", params, MINIWORLD_ENCODER, 30, "open_room")
  assert train.main(["--run-dir", str(tmp_path / "r"), "--encoder", "online", "--encoder-init", str(enc)]) == 2
  err = capsys.readouterr().err
  assert "enc30 takes 30 inputs, but this env gives 40" in err


def test_analysis_helpers_on_hand_built_windows():
  starts = np.array([[1, 0, 0, 1, 0, 0]])
  np.testing.assert_array_equal(step_in_episode(starts), [[0, 1, 2, 0, 1, 2]])
  x = np.zeros((1, 6, 3))  # 1 landmark feature + 2 velocity
  x[0, 1, 0] = 0.5
  x[0, 2, 1] = 1.0  # velocity only: no landmark
  # Counts restart at an episode start (h0 tells the start position there).
  np.testing.assert_array_equal(steps_since_landmark(x, starts, 1), [[0, 0, 1, 0, 1, 2]])
  x[0, 4, 0] = 1.0
  d = darken(x, 3, 1)
  assert d[0, 4, 0] == 0 and x[0, 4, 0] == 1.0 and d[0, 2, 1] == 1.0 and d[0, 1, 0] == 0.5
  th = np.array([0.3, -3.0])
  pred = np.stack([np.sin(th + np.array([0.1, -0.2])), np.cos(th + np.array([0.1, -0.2]))], -1)
  np.testing.assert_allclose(heading_error(pred, th), [0.1, 0.2], atol=1e-9)
  pos = np.array([[0.5, 0.5], [0.6, 0.4], [9.5, 9.5]])
  maps, visits = rate_maps(pos, np.array([[1.0], [3.0], [-1.0]]), (0, 0, 10, 10), 10)
  assert visits[0, 0] == 2 and visits[9, 9] == 1 and visits.sum() == 3
  assert maps[0, 0, 0] == 2.0 and maps[0, 9, 9] == -1.0 and np.isnan(maps[0, 5, 5])


def test_the_pipeline_commands_end_to_end(tmp_path, capsys):
  run = tmp_path / "gt"
  assert train.main(["--run-dir", str(run), "--total-steps", "2048", "--num-envs", "16", "--rollout-length", "16",
                     "--minibatch-size", "64", "--eval-episodes", "8", "--max-steps", "40"]) == 0
  data = tmp_path / "d.npz"
  assert cli.main(["collect", "--scene", "open_room", "--out", str(data), "--windows", "24", "--length", "40",
                   "--max-steps", "40", "--policy", str(run)]) == 0
  enc = tmp_path / "enc"
  base = ["train", "--scene", "open_room", "--dataset", str(data), "--out", str(enc), "--batch", "8",
          "--min-length", "5", "--steps-per-call", "10"]
  assert cli.main(base + ["--steps", "20"]) == 0
  assert cli.main(base + ["--steps", "40", "--resume"]) == 0
  rows = [json.loads(l) for l in (enc / "metrics.jsonl").read_text().splitlines()]
  assert [r["step"] for r in rows] == [10, 20, 30, 40]  # resumed at 20, nothing redone or lost
  seconds = [r["seconds"] for r in rows]
  assert seconds == sorted(seconds)  # training time adds up over the resume instead of restarting at 0
  assert json.loads((enc / "encoder.json").read_text())["seconds"] >= seconds[-1]
  assert cli.main(base + ["--steps", "40", "--resume", "--learning-rate", "0.1"]) == 2
  assert "other settings" in capsys.readouterr().err
  assert cli.main(["evaluate", "--run", str(run), "--encoder", str(enc), "--episodes", "8"]) == 0
  rec = json.loads((enc / "dropin_eval.json").read_text())
  assert rec["per_seed"][0]["episodes"] == 8 and rec["per_seed"][0]["code_mse"] > 0
  assert rec["code_read_by_policy"].startswith("encoder")
  # The CLI is a shell over the Python API: the same call there gives the same record.
  again = eden_jax.evaluate_dropin(run, enc, episodes=8, out=tmp_path / "api")
  assert again["per_seed"] == rec["per_seed"] and (tmp_path / "api" / "dropin_eval.json").is_file()
  assert cli.main(["analyze", "--encoder", str(enc), "--windows", "8", "--length", "30", "--darkness-after",
                   "10"]) == 0
  for name in ("heatmaps", "gridness", "decoding", "darkness"):
    assert (enc / "analysis" / f"{name}.json").is_file() and (enc / "analysis" / f"{name}.png").is_file()
  summary = json.loads((enc / "analysis" / "summary.json").read_text())
  assert summary["last_step_in_episode"] == 30
  # Bad input: a dataset from another scene, a missing one.
  assert cli.main(["train", "--scene", "complex_room", "--dataset", str(data), "--out", str(tmp_path / "x")]) == 2
  assert "collected in 'open_room'" in capsys.readouterr().err
  assert cli.main(["train", "--dataset", str(tmp_path / "none.npz"), "--out", str(tmp_path / "x")]) == 2
  assert "does not exist" in capsys.readouterr().err


def test_collect_without_a_length_records_windows_of_max_steps(tmp_path, capsys):
  # --length 0 (the default) is "one window per episode of --max-steps"; it was refused as non-positive before,
  # so the documented default command failed in the office pipeline.
  data = tmp_path / "d.npz"
  assert cli.main(["collect", "--scene", "open_room", "--out", str(data), "--windows", "4", "--batch", "4",
                   "--max-steps", "12"]) == 0
  with np.load(data) as f:
    assert json.loads(str(f["meta"]))["length"] == 12 and f["inputs"].shape[:2] == (4, 12)
  capsys.readouterr()
  assert cli.main(["collect", "--scene", "open_room", "--out", str(data), "--length", "-1"]) == 2
  assert "length must be positive, got -1" in capsys.readouterr().err
  assert cli.main(["analyze", "--encoder", str(tmp_path / "enc"), "--length", "0"]) == 2  # no default there
  assert "length must be positive, got 0" in capsys.readouterr().err
  # The same named error from the Python API.
  with pytest.raises(pipeline.PipelineError, match="windows must be positive, got -3"):
    eden_jax.collect_dataset("open_room", data, windows=-3)


def test_darkness_zeroes_landmarks_from_a_step_on_and_keeps_velocity():
  n, t = 4, 30
  data = {"inputs": jnp.ones((n, t, 5)), "targets": jnp.zeros((n, t, 3)),
          "starts": jnp.zeros((n, t), jnp.uint8).at[:, 0].set(1)}
  seq = sample_batch(jax.random.PRNGKey(1), data, batch=32, min_length=10, max_length=20, darkness=1.0)
  x, mask = np.asarray(seq["inputs"]), np.asarray(seq["mask"])
  assert np.all(x[..., 3:] == 1.0)  # velocity always kept
  for b in range(32):
    lit = x[:, b, :3].any(-1)
    first_dark = int(np.argmin(lit))
    assert not lit[first_dark:].any() and lit[:first_dark].all()  # dark from one step on, for good
    assert first_dark < mask[:, b].sum()  # ... and that step lies inside the sub-sequence
  light = sample_batch(jax.random.PRNGKey(1), data, batch=32, min_length=10, max_length=20, darkness=0.0)
  assert np.all(np.asarray(light["inputs"]) == 1.0)
