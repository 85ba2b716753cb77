"""The image and detector baselines: the CNN policy, image observations in the trainer, the size table."""


import jax
import jax.numpy as jnp
import numpy as np
import pytest

from eden_jax import train
from eden_jax.analysis.model_sizes import PAPER, mb, model_sizes
from eden_jax.envs import SensorConfig, make_env
from eden_jax.envs.camera import CameraConfig
from eden_jax.networks.cnn import ImageActorCritic, check_image_size, conv_output_size
from eden_jax.ppo.config import preset
from eden_jax.ppo.training import Trainer

SMALL = 36  # the smallest image the paper's convolutions take


def test_the_convolutions_flatten_a_96_pixel_image_to_4096_features():
  assert conv_output_size(96) == 8 and 8 * 8 * 64 == 4096
  assert conv_output_size(SMALL) == 1 and conv_output_size(SMALL - 1) == 0
  check_image_size(SMALL, SMALL)
  with pytest.raises(ValueError, match="at least 36 x 36"):
    check_image_size(35, 96)


def test_parameter_counts_by_hand_and_against_the_papers_table():
  sizes = model_sizes()
  conv = (8 * 8 * 3 * 32 + 32) + (4 * 4 * 32 * 64 + 64) + (3 * 3 * 64 * 64 + 64)
  heads = lambda n: n * 4 + 4 + n + 1  # actor (2 x 2 Gaussian parameters) and critic
  assert sizes["image"]["policy"] == conv + 4096 * 256 + 256 + heads(256 + 2)
  mlp = lambda n: (n * 128 + 128) + 2 * (128 * 128 + 128) + (128 * 64 + 64) + heads(64)
  assert sizes["position"]["policy"] == mlp(6) and sizes["grid"]["policy"] == mlp(76)
  for m in sizes:  # the paper's MB (fp32, MiB) within rounding
    assert abs(mb(sizes[m]["policy"]) - PAPER[m][0]) <= 0.02, m
  assert abs(mb(sizes["grid"]["encoder"]) - PAPER["grid"][2]) <= 0.02


@pytest.fixture(scope="module")
def image_trainer():
  cfg = preset("fast", "cpu", modality="image", image_size=SMALL, num_envs=8, rollout_length=8, minibatch_size=32,
               max_steps=40)
  env = make_env("open_room", modality="image", max_steps=40, sensors=SensorConfig(camera=CameraConfig(SMALL, SMALL)))
  return Trainer(env, cfg)


def test_image_observations_stay_uint8_in_the_rollout_and_train(image_trainer):
  tr = image_trainer
  ts = tr.init_seeds([0])
  one = jax.tree.map(lambda x: x[0], ts)
  _, _, _, traj = jax.jit(lambda s: tr._rollout(s, jax.random.PRNGKey(1), 0.0))(one)
  assert traj["obs"]["image"].dtype == jnp.uint8 and traj["obs"]["image"].shape == (8, 8, SMALL, SMALL, 3)
  assert traj["terminal_obs"] is None and traj["truncated_value"].shape == (8, 8)  # no second image buffer
  assert int(jnp.max(traj["obs"]["image"])) > 0
  ts, m = tr.run(ts, 2)
  assert np.all(np.isfinite(np.asarray(m["loss/total"])))
  # The CNN read the image: its gradient moved the first convolution.
  fresh = tr.init_seeds([0])
  k0 = lambda s: np.asarray(s.params["params"]["conv_0"]["kernel"])
  assert not np.allclose(k0(ts), k0(fresh))


def test_image_seeds_in_turn_equal_the_seeds_vmapped(image_trainer):
  # The CPU preset runs the image modality's seeds in turn (lax.map); vmapped, the same two seeds give the
  # same parameters (there the convolutions are grouped over the seeds).
  assert image_trainer.cfg.run.seed_loop == "map"
  vmapped = Trainer(image_trainer.env, image_trainer.cfg.override(seed_loop="vmap"))
  a, m_a = image_trainer.run(image_trainer.init_seeds([0, 1]), 1)
  b, m_b = vmapped.run(vmapped.init_seeds([0, 1]), 1)
  for x, y in zip(jax.tree.leaves(a.params), jax.tree.leaves(b.params)):
    np.testing.assert_allclose(np.asarray(x), np.asarray(y), atol=1e-5, rtol=0)
  np.testing.assert_allclose(np.asarray(m_a["loss/total"]), np.asarray(m_b["loss/total"]), rtol=1e-4, atol=1e-6)
  k0 = np.asarray(a.params["params"]["conv_0"]["kernel"])
  assert not np.allclose(k0[0], k0[1])  # two seeds, not one twice


def test_truncated_steps_bootstrap_from_their_terminal_image():
  """The image trainer renders terminal images only for truncated episodes and takes V(obs[t + 1]) from the
  next step's forward pass: its next values equal V(info['terminal_obs']) of the dense env, replayed with
  the rollout's actions, on every step that bootstraps (all but the terminated ones)."""
  cfg = preset("fast", "cpu", modality="image", image_size=SMALL, num_envs=8, rollout_length=12, minibatch_size=32,
               max_steps=5)
  dense = make_env("open_room", modality="image", max_steps=5, sensors=SensorConfig(camera=CameraConfig(SMALL, SMALL)))
  tr = Trainer(dense, cfg)
  assert tr.env.terminal_obs is False and tr._terminal_chunk == 1  # 8 envs: one per loop pass
  ts = jax.tree.map(lambda x: x[0], tr.init_seeds([0]))
  env_state, _, _, traj = jax.jit(lambda s: tr._rollout(s, jax.random.PRNGKey(1), 0.0))(ts)
  values, next_values = jax.jit(lambda *a: tr._bootstrap_values(ts, ts.normalizer, None, *a))(env_state, traj)
  # Replay: the dense wrapper from the same start with the same actions.
  step = jax.jit(jax.vmap(dense.step))
  value = jax.jit(lambda o: tr._values(ts.params, tr.normalize(ts.normalizer, o)))
  s = ts.env_state
  ref, ref_values = [], []
  for t in range(12):
    ref_values.append(value(s.obs))  # V(obs[t]) of the replayed state, independent of the rollout's own passes
    s = step(s, tr.dist.postprocess(traj["raw_action"][t]))
    ref.append(value(s.info["terminal_obs"]))
  ref = np.stack([np.asarray(r) for r in ref])
  trunc, done = np.asarray(traj["truncation"]) > 0, np.asarray(traj["done"]) > 0
  assert trunc.sum() >= 8 and (~done).sum() > 0  # every env truncated at step 5 and 10, most steps go on
  boots = trunc | ~done
  np.testing.assert_allclose(np.asarray(next_values)[boots], ref[boots], rtol=1e-5, atol=1e-5)
  np.testing.assert_allclose(np.asarray(values), np.stack([np.asarray(v) for v in ref_values]), rtol=1e-5, atol=1e-5)


def test_fast_cnn_variants_train():
  # The GPU variants run through the whole trainer (bfloat16 convolutions, space-to-depth) with float32 losses.
  cfg = preset("fast", "cpu", modality="image", image_size=SMALL, num_envs=8, rollout_length=8, minibatch_size=32,
               max_steps=40, cnn_dtype="bfloat16", cnn_space_to_depth=True)
  env = make_env("open_room", modality="image", max_steps=40, sensors=SensorConfig(camera=CameraConfig(SMALL, SMALL)))
  tr = Trainer(env, cfg)
  ts = tr.init_seeds([0])
  before = np.asarray(ts.params["params"]["conv_0"]["kernel"])  # run() donates the state
  ts, m = tr.run(ts, 1)
  assert m["loss/total"].dtype == jnp.float32 and np.all(np.isfinite(np.asarray(m["loss/total"])))
  assert ts.params["params"]["conv_0"]["kernel"].dtype == jnp.float32
  assert not np.allclose(np.asarray(ts.params["params"]["conv_0"]["kernel"]), before)


def test_the_policy_depends_on_the_image():
  net = ImageActorCritic(2)
  rng = np.random.default_rng(0)
  a = {"image": jnp.asarray(rng.integers(0, 255, (2, SMALL, SMALL, 3)), jnp.uint8), "vector": jnp.zeros((2, 2))}
  params = net.init(jax.random.PRNGKey(0), a)
  b = {**a, "image": a["image"][::-1]}
  la, va = net.apply(params, a)
  lb, vb = net.apply(params, b)
  np.testing.assert_allclose(np.asarray(va)[::-1], np.asarray(vb), rtol=1e-5)
  assert not np.allclose(np.asarray(va)[0], np.asarray(va)[1])


@pytest.mark.parametrize("size", [96, 36, 41])
def test_cnn_variants_compute_the_same_function(size):
  # The reference: flax's own nn.Conv stack with the same parameters (what the paper's CNN is).
  import flax.linen as nn

  from eden_jax.networks.cnn import CONVS

  rng = np.random.default_rng(size)
  obs = {"image": jnp.asarray(rng.integers(0, 255, (3, size, size, 3)), jnp.uint8),
         "vector": jnp.asarray(rng.normal(size=(3, 2)), jnp.float32)}
  base = ImageActorCritic(2)
  params = base.init(jax.random.PRNGKey(1), obs)
  x = obs["image"].astype(jnp.float32) / 255.0
  for i, (feat, k, st) in enumerate(CONVS):
    x = nn.relu(nn.Conv(feat, (k, k), strides=(st, st), padding="VALID").apply(
        {"params": params["params"][f"conv_{i}"]}, x))
  ref = np.asarray(x.reshape(3, -1))
  out = {}
  for name, net in {"direct": base, "s2d": ImageActorCritic(2, space_to_depth=True),
                    "bf16": ImageActorCritic(2, dtype=jnp.bfloat16),
                    "bf16+s2d": ImageActorCritic(2, dtype=jnp.bfloat16, space_to_depth=True)}.items():
    assert jax.tree.map(jnp.shape, net.init(jax.random.PRNGKey(1), obs)) == jax.tree.map(jnp.shape, params)
    out[name] = net.apply(params, obs)
  # The extractor of the direct path is nn.Conv's; its value head reads those features.
  w = params["params"]
  proj = np.maximum(ref @ np.asarray(w["projection"]["kernel"]) + np.asarray(w["projection"]["bias"]), 0)
  h = np.concatenate([proj, np.asarray(obs["vector"])], -1)
  value = h @ np.asarray(w["critic"]["kernel"])[:, 0] + np.asarray(w["critic"]["bias"])[0]
  np.testing.assert_allclose(np.asarray(out["direct"][1]), value, rtol=1e-4, atol=1e-5)
  np.testing.assert_allclose(np.asarray(out["s2d"][1]), value, rtol=1e-4, atol=1e-5)
  np.testing.assert_allclose(np.asarray(out["s2d"][0]), np.asarray(out["direct"][0]), atol=1e-5)
  for name in ("bf16", "bf16+s2d"):  # bfloat16 keeps ~3 significant digits
    assert out[name][1].dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(out[name][1]), value, atol=0.05 * np.abs(value).max() + 1e-3)


@pytest.mark.parametrize("stride, kernel", [(4, 8), (2, 4), (1, 3)])
def test_the_patch_kernel_gradient_is_the_hand_summed_one(stride, kernel):
  # dL/dk[i, j, c, f] = sum over n, h, w of x[n, s h + i, s w + j, c] dy[n, h, w, f], summed by numpy loops.
  from eden_jax.networks.cnn import conv_with_patch_kernel_grad

  rng = np.random.default_rng(stride)
  x = rng.normal(size=(2, 13, 11, 3)).astype(np.float32)
  k = rng.normal(size=(kernel, kernel, 3, 5)).astype(np.float32)
  y, vjp = jax.vjp(lambda x_, k_: conv_with_patch_kernel_grad(x_, k_, stride), jnp.asarray(x), jnp.asarray(k))
  dy = rng.normal(size=y.shape).astype(np.float32)
  dx, dk = vjp(jnp.asarray(dy))
  ref = np.zeros_like(k)
  for i in range(kernel):
    for j in range(kernel):
      patch = x[:, i:i + stride * (y.shape[1] - 1) + 1:stride, j:j + stride * (y.shape[2] - 1) + 1:stride]
      ref[i, j] = np.einsum("nhwc,nhwf->cf", patch, dy)
  np.testing.assert_allclose(np.asarray(dk), ref, rtol=1e-4, atol=1e-4)
  # The input gradient is XLA's own (unchanged).
  ref_dx = jax.vjp(lambda x_: jax.lax.conv_general_dilated(x_, jnp.asarray(k), (stride, stride), "VALID",
                                                            dimension_numbers=("NHWC", "HWIO", "NHWC")),
                   jnp.asarray(x))[1](jnp.asarray(dy))[0]
  np.testing.assert_allclose(np.asarray(dx), np.asarray(ref_dx), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("s2d", [False, True])
def test_patch_kernel_gradients_equal_xlas_inside_a_loop(s2d):
  # What the patches are for: PPO's minibatch loop. Same parameters, same minibatches, two kernel gradients.
  rng = np.random.default_rng(3)
  obs = {"image": jnp.asarray(rng.integers(0, 255, (2, 4, 41, 41, 3)), jnp.uint8),
         "vector": jnp.asarray(rng.normal(size=(2, 4, 2)), jnp.float32)}
  nets = {g: ImageActorCritic(2, space_to_depth=s2d, kernel_grad=g) for g in ("xla", "patches")}
  params = nets["xla"].init(jax.random.PRNGKey(0), jax.tree.map(lambda v: v[0], obs))

  def grads(net):
    loss = lambda p, mb: jnp.sum(net.apply(p, mb)[0] ** 2) + jnp.sum(net.apply(p, mb)[1])
    return jax.jit(lambda p: jax.lax.scan(lambda c, mb: (c, jax.grad(loss)(p, mb)), 0, obs)[1])(params)

  a, b = grads(nets["xla"]), grads(nets["patches"])
  for (path, u), v in zip(jax.tree_util.tree_leaves_with_path(a), jax.tree.leaves(b)):
    np.testing.assert_allclose(np.asarray(v), np.asarray(u), rtol=1e-4, atol=1e-5 * float(np.abs(u).max()),
                               err_msg=jax.tree_util.keystr(path))
  with pytest.raises(ValueError, match="kernel_grad"):
    ImageActorCritic(2, kernel_grad="fft").init(jax.random.PRNGKey(0), jax.tree.map(lambda v: v[0], obs))


@pytest.mark.parametrize("args, message", [
    (["--modality", "image", "--image-size", "20"], "at least 36 x 36"),
    (["--modality", "grid", "--image-size", "64"], "image modality only"),
    (["--modality", "grid", "--cnn-space-to-depth"], "image modality only"),
    (["--modality", "grid", "--cnn-kernel-grad", "patches"], "image modality only"),
    (["--modality", "image", "--image-size", "36", "--cnn-kernel-grad", "fft"], "cnn-kernel-grad"),
    (["--modality", "image", "--image-size", "36", "--cnn-dtype", "float16"], "cnn-dtype"),
    (["--modality", "position", "--detector-noise", "0.1"], "detector modality only"),
    (["--modality", "detector", "--detector-miss-rate", "1.5"], "detector-miss-rate"),
    (["--modality", "image", "--encoder", "online"], "needs modality grid"),
])
def test_bad_baseline_options_fail_before_compiling(args, message, capsys, tmp_path):
  assert train.main(["--run-dir", str(tmp_path / "r"), *args]) == 2
  assert message in capsys.readouterr().err
  assert not (tmp_path / "r").exists()


def test_detector_miss_rate_and_noise(scenes):
  from eden_jax.envs.sensors import Sensors
  from eden_jax import gridcode

  scene = scenes["open_room"]
  grid = gridcode.GridCodeConfig()
  pose = jnp.asarray([scene.goal_xy[0] - 3.0, scene.goal_xy[1], 0.0])  # facing the goal from 3 m
  ideal = Sensors(scene, grid, SensorConfig()).detector(pose, jax.random.PRNGKey(0))
  assert float(ideal[1]) > 0.99  # seen dead ahead: (sin 0, cos 0)
  blind = Sensors(scene, grid, SensorConfig(detector_miss_rate=1.0))
  assert np.all(np.asarray(blind.detector(pose, jax.random.PRNGKey(0))) == 0)
  noisy = Sensors(scene, grid, SensorConfig(detector_noise=0.2))
  u = [float(np.arcsin(noisy.detector(pose, jax.random.PRNGKey(i))[0]) * 2 / np.pi) for i in range(200)]
  assert 0.15 < np.std(u) < 0.25 and abs(np.mean(u)) < 0.05


def test_fast_preset_image_defaults_give_way_to_explicit_options():
  from eden_jax.ppo.config import preset

  gpu = preset("fast", "gpu", modality="image")
  assert (gpu.ppo.epochs, gpu.network.cnn_dtype, gpu.network.cnn_space_to_depth) == (3, "bfloat16", True)
  cpu = preset("fast", "cpu", modality="image")
  assert (cpu.ppo.epochs, cpu.network.cnn_dtype, cpu.network.cnn_space_to_depth) == (3, "float32", False)
  mine = preset("fast", "gpu", modality="image", epochs=4, cnn_dtype="float32", cnn_space_to_depth=False)
  assert (mine.ppo.epochs, mine.network.cnn_dtype, mine.network.cnn_space_to_depth) == (4, "float32", False)
  assert preset("fast", "gpu", modality="grid").ppo.epochs == 4  # the vector modalities keep 4
  # The image modality's seeds run in turn (lax.map) on the CPU and in the GPU's fast preset; the GPU's
  # small-batch presets vmap them, as do the vectors and images' seeds sharded over devices (lax.map cannot split).
  assert [preset(n, "cpu", modality="image").run.seed_loop for n in ("fast", "paper", "budget")] == ["map"] * 3
  gpu_loops = [preset(n, "gpu", modality="image").run.seed_loop for n in ("fast", "paper", "budget")]
  assert gpu_loops == ["map", "vmap", "vmap"]
  assert (preset("fast", "gpu").run.seed_loop, preset("fast", "cpu").run.seed_loop) == ("vmap", "vmap")
  assert preset("fast", "gpu", modality="image", shard="seeds", devices=4).run.seed_loop == "vmap"
  assert preset("fast", "gpu", modality="image", shard="seeds").run.seed_loop == "map"  # one device: nothing to split
  assert preset("fast", "cpu", modality="image", seed_loop="vmap").run.seed_loop == "vmap"
