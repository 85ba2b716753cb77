"""The config tree: each layer's section validates itself, the flat names (the flags) map onto the sections and
back, config.json holds the tree, and the flat config.json of runs written before the tree still loads."""

import json

import pytest

from eden_jax.config_checks import ConfigError, flag
from eden_jax.encoder.config import OnlineEncoderConfig
from eden_jax.envs.options import EnvOptions
from eden_jax.networks.config import NetworkConfig
from eden_jax.ppo.config import PPOConfig, RunConfig, TrainConfig, preset, validate


@pytest.mark.parametrize("section, match", [
    (EnvOptions(modality="sonar"), "unknown modality 'sonar'"),
    (EnvOptions(lidar_noise=0.1), "apply with --lidar only"),
    (EnvOptions(scene="complex_room", control_period=1.0), "control-period applies to the office"),
    (NetworkConfig(policy="lstm"), "unknown policy 'lstm'"),
    (NetworkConfig(hidden=(64, 0)), "hidden widths must be positive"),
    (PPOConfig(gamma=1.5), "gamma must lie in"),
    (PPOConfig(num_envs=6, rollout_length=10, minibatch_size=7), "minibatch-size 7 does not divide"),
    (RunConfig(seed_loop="pmap"), "unknown seed-loop 'pmap'"),
    (RunConfig(eval_episodes=0), "eval-episodes must be positive"),
    (OnlineEncoderConfig(mix=(0.5, 0.1)), "encoder-mix needs two fractions"),
    (OnlineEncoderConfig(arch="transformer"), "unknown encoder-arch 'transformer'"),
    (OnlineEncoderConfig(epochs=0), "encoder-epochs must be positive"),
])
def test_each_section_names_its_bad_field_as_its_flag(section, match):
  with pytest.raises(ConfigError, match=match):
    section.validate()


def test_flags_of_the_online_encoder_keep_their_names():
  assert flag(OnlineEncoderConfig, "mix") == "encoder-mix" and flag(OnlineEncoderConfig, "rl_grad") == "encoder-rl-grad"
  assert flag(OnlineEncoderConfig, "visual_extractor") == "visual-extractor"
  names = {f.name for f in TrainConfig.flat_fields()}
  assert {"num_envs", "scene", "policy", "devices", "encoder", "encoder_mix", "visual_extractor"} <= names
  assert not {"mix", "arch", "rl_grad"} & names  # the sections' short names never leak into the flags


@pytest.mark.parametrize("name, overrides", [
    ("fast", {}),
    ("paper", {"scene": "office_open", "modality": "position", "position_encoding": "heading"}),
    ("fast", {"encoder": "online", "encoder_mix": (0.0, 0.5), "encoder_envs": 16, "num_envs": 32}),
    ("fast", {"scene": "procedural", "modality": "position", "layout_rooms_max": 3, "layout_door_min": 1.2}),
])
def test_flat_names_and_json_round_trip(name, overrides):
  cfg = preset(name, "cpu", **overrides)
  validate(cfg)
  assert TrainConfig.from_flat(**cfg.flat()) == cfg
  assert TrainConfig.from_json(cfg.to_json()) == cfg
  tree = json.loads(cfg.to_json())
  assert set(tree) == {"preset", "env", "layout", "network", "ppo", "run", "online_encoder"}
  assert (tree["online_encoder"] is None) == ("encoder" not in overrides)


def test_sections_land_where_their_layers_read_them():
  cfg = preset("fast", "cpu", encoder="online", encoder_mix=(0.2, 0.6), num_envs=32, lidar=True, hidden=(64, 64),
               eval_episodes=20)
  assert cfg.online_encoder.mix == (0.2, 0.6) and cfg.ppo.num_envs == 32 and cfg.env.lidar
  assert cfg.network.hidden == (64, 64) and cfg.run.eval_episodes == 20 and cfg.encoder == "online"
  off = cfg.override(encoder="none")
  assert off.online_encoder is None and off.ppo.num_envs == 32
  lay = preset("fast", "cpu", scene="procedural", layout_rooms_max=3, layout_arena_min=9.0).layout
  assert (lay.rooms_max, lay.arena_min, flag(lay, "door_max")) == (3, 9.0, "layout-door-max")
  # The paper preset's gazebo encoder comes with the online encoder only.
  assert preset("paper", "cpu", scene="office_open", encoder="online", policy="mlp").online_encoder.arch == "gazebo"


def test_online_encoder_options_without_the_encoder_are_an_error(capsys):
  with pytest.raises(ConfigError, match="encoder-mix configure the online encoder"):
    preset("fast", "cpu", encoder_mix=(0.0, 0.5))
  from eden_jax import train

  assert train.main(["--encoder-epochs", "2"]) == 2
  assert "encoder-epochs configure the online encoder" in capsys.readouterr().err


def test_rules_between_sections_are_the_roots():
  with pytest.raises(ConfigError, match="cnn-dtype, cnn-space-to-depth and cnn-kernel-grad apply to the image"):
    validate(TrainConfig(network=NetworkConfig(cnn_dtype="bfloat16")))
  with pytest.raises(ConfigError, match="needs modality grid"):
    validate(TrainConfig.from_flat(modality="position", encoder="online"))
  with pytest.raises(ConfigError, match="the recurrent policy trains on whole env sequences"):
    validate(TrainConfig.from_flat(policy="recurrent", num_envs=6, rollout_length=64, minibatch_size=96))


def test_a_flat_config_json_of_an_older_run_migrates():
  old = {**preset("paper", "cpu", scene="office_open").flat(),  # what runs wrote before the tree: every field flat,
         "encoder_arch": "gazebo", "encoder_mix": [0.1, 0.4], "visual_extractor": "random_patches"}  # encoder's too
  cfg = TrainConfig.from_json(json.dumps(old))
  assert cfg.online_encoder is None and cfg.network.policy == "recurrent" and cfg.ppo.num_envs == 6
  online = {**old, "encoder": "online", "policy": "mlp", "encoder_mix": [0.0, 0.3]}
  assert TrainConfig.from_json(json.dumps(online)).online_encoder == OnlineEncoderConfig(arch="gazebo", mix=(0.0, 0.3))
  with pytest.raises(ConfigError, match="unknown fields"):
    TrainConfig.from_json(json.dumps({**old, "warp_drive": True}))
  with pytest.raises(ConfigError, match="config.json's ppo has unknown fields"):
    TrainConfig.from_json(json.dumps({"ppo": {"warp_drive": 1}}))
