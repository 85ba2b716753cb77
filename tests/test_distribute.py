"""Data-parallel training on 4 forced CPU devices (run in a subprocess: the device count is fixed when jax
starts): the same parameters as one device, checkpoints that resume on other device counts, the scale bench,
and clear errors for layouts that cannot hold the run."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from eden_jax import train
from eden_jax.ppo.config import ConfigError, preset, validate

SCRIPT = textwrap.dedent(r"""
    import json, sys
    from pathlib import Path
    import jax, numpy as np
    from eden_jax import bench, train
    from eden_jax.envs import make_env
    from eden_jax.ppo import checkpoint
    from eden_jax.ppo.config import load_run_config, preset
    from eden_jax.ppo.training import Trainer
    from eden_jax.train import build_trainer

    out, work = {"device_count": jax.device_count()}, Path(sys.argv[1])
    def maxdiff(a, b):
      return max(float(np.max(np.abs(np.asarray(x) - np.asarray(y)))) for x, y in
                 zip(jax.tree.leaves(a), jax.tree.leaves(b)))

    # 1. One program on meshes of 1, 2 and 4 devices, both layouts.
    cfg = preset("fast", "cpu", scene="open_room", num_envs=8, rollout_length=8, minibatch_size=16, epochs=2,
                 max_steps=30)
    params = {}
    for layout, seeds in (("envs", [0]), ("seeds", [0, 1, 2, 3])):
      for n in (1, 4):
        tr = Trainer(make_env("open_room", max_steps=30), cfg)
        ts = tr.distribute(tr.init_seeds(seeds), n, layout)
        ts, m = tr.run(ts, 2)
        params[(layout, n)] = jax.device_get(ts.params)
        if n == 4:
          out[f"{layout}_sharding"] = list(jax.tree.leaves(ts.env_state)[0].sharding.spec)
      out[f"{layout}_diff_4"] = maxdiff(params[(layout, 1)], params[(layout, 4)])

    # 1b. Each device computes its quarter of a minibatch (256 rows -> 64 per device), not all of it.
    import re
    c2 = preset("fast", "cpu", scene="open_room", num_envs=64, rollout_length=8, minibatch_size=256, epochs=1,
                max_steps=30, hidden=(96, 96, 96, 48))
    tr = Trainer(make_env("open_room", max_steps=30), c2)
    ts = tr.distribute(tr.init_seeds([0]), 4, "envs")
    tr.compile(ts, 1)
    hlo = tr._compiled[tr._key(ts, 1)].as_text()
    out["activation_rows"] = sorted({int(r) for r in re.findall(r"f32\[(\d+),96\]", hlo)})

    # 2. A checkpoint written on 4 devices resumes on 1 and on 2 (the CLI), against a straight 1-device run.
    base = ["--scene", "open_room", "--num-envs", "8", "--rollout-length", "8", "--minibatch-size", "16",
            "--epochs", "2", "--max-steps", "30", "--iterations-per-call", "2", "--checkpoint-every", "1",
            "--eval-episodes", "4"]
    def final(run):
      c = load_run_config(run)
      tr = build_trainer(c)
      return checkpoint.restore(checkpoint.manager(run), tr.init_seeds([c.ppo.seed]))
    import shutil
    assert train.main([*base, "--total-steps", "256", "--devices", "1", "--run-dir", str(work / "straight")]) == 0
    assert train.main([*base, "--total-steps", "128", "--devices", "4", "--run-dir", str(work / "on4")]) == 0
    for n in (1, 2):
      run = work / f"from4to{n}"
      shutil.copytree(work / "on4", run)  # the same 4-device checkpoint, resumed on n devices
      assert train.main(["--resume", str(run), "--total-steps", "256", "--devices", str(n)]) == 0
      step, st = final(run)
      out[f"resume_on_{n}_step"] = step
      out[f"resume_on_{n}_diff"] = maxdiff(st.params, final(work / "straight")[1].params)

    # 3. The scale bench on the forced devices.
    bench.main(["scale", "--scene", "open_room", "--num-envs", "16", "--iterations", "1", "--repeats", "1",
                "--devices", "1", "4", "--out", str(work / "scale.json")])
    out["scale"] = json.loads((work / "scale.json").read_text())["rows"]
    print("RESULT" + json.dumps(out, default=float))
""")


@pytest.fixture(scope="module")
def forced(tmp_path_factory):
  work = tmp_path_factory.mktemp("dist")
  # XLA's quickest compiles (LLVM -O0, as the experiments' smokes): every program here is compiled, run once or
  # twice and compared with another of the same process, which the rounding of -O0 does not separate.
  env = {**os.environ, "JAX_PLATFORMS": "cpu",
         "XLA_FLAGS": "--xla_force_host_platform_device_count=4 --xla_backend_optimization_level=0"}
  proc = subprocess.run([sys.executable, "-c", SCRIPT, str(work)], env=env, capture_output=True, text=True,
                        timeout=1200, cwd=Path(__file__).parent.parent)
  line = next((l for l in proc.stdout.splitlines() if l.startswith("RESULT")), None)
  assert line is not None, proc.stdout[-3000:] + proc.stderr[-3000:]
  return json.loads(line[len("RESULT"):])


def test_four_devices_give_the_parameters_of_one(forced):
  assert forced["device_count"] == 4
  assert forced["envs_sharding"] == [None, "data"]  # [seeds, envs, ...]: the env axis split
  assert forced["seeds_sharding"] == ["data"]
  for key in ("envs_diff_4", "seeds_diff_4"):
    assert forced[key] < 1e-5, (key, forced[key])


def test_each_device_computes_its_share_of_a_minibatch(forced):
  rows = forced["activation_rows"]
  assert 64 in rows and 256 not in rows, rows  # a 256-row minibatch runs as 64 rows on each of 4 devices
  assert 16 in rows  # the rollout: 16 of the 64 envs per device


def test_a_checkpoint_written_on_four_devices_resumes_on_one_and_on_two(forced):
  for n in (1, 2):
    assert forced[f"resume_on_{n}_step"] == 256
    assert forced[f"resume_on_{n}_diff"] < 1e-5, forced[f"resume_on_{n}_diff"]


def test_the_scale_bench_runs_on_forced_devices(forced):
  rows = forced["scale"]
  assert [r["devices"] for r in rows] == [1, 4] and [r["num_envs"] for r in rows] == [16, 64]  # weak scaling
  assert rows[1]["env_steps_per_s"] > 0
  # Weak-scaling efficiency, by hand from the rows' own rates: (4-device rate) / (4 x 1-device rate).
  want = rows[1]["env_steps_per_s"] / (4 * rows[0]["env_steps_per_s"])
  assert rows[1]["scaling_efficiency"] == pytest.approx(want, rel=1e-12) and 0 < want
  # Each row's rate is its own training record's (the bench's timing, not recomputed here).
  assert all(r["env_steps_per_s"] == r["train"]["env_steps_per_s"] for r in rows)


def test_a_batch_that_does_not_split_over_the_devices_is_named(capsys):
  with pytest.raises(ConfigError, match="num-envs 6 does not split evenly over 4 devices"):
    validate(preset("fast", "cpu", num_envs=6, minibatch_size=128, devices=4))
  with pytest.raises(ConfigError, match="num-seeds 3 does not split evenly over 2 devices"):
    validate(preset("fast", "cpu", num_seeds=3, devices=2, shard="seeds"))
  # More devices than this (one-device) process has: a message and exit 2, before any training.
  assert train.main(["--devices", "4", "--total-steps", "1024", "--num-envs", "8", "--rollout-length", "8",
                     "--minibatch-size", "16", "--run-dir", "/tmp/eden_jax_no_run"]) == 2
  assert "4 devices requested but 1 available" in capsys.readouterr().err
