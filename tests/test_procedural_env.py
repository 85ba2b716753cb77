"""The env on procedural layouts: rays against analytic geometry, a move into a wall rejected, the goal's code in
the observation, a new layout at every reset, and a tiny PPO run that learns (against a learning rate of 0 in the
same program)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from eden_jax import gridcode
from eden_jax.config_checks import ConfigError
from eden_jax.envs import AutoReset
from eden_jax.envs.procedural_env import ProceduralConfig, ProceduralNavEnv, make_procedural_env
from eden_jax.scenes import procedural as pr

SMALL = pr.LayoutOptions(arena_min=6.0, arena_max=7.0, rooms_min=1, rooms_max=2, min_room_side=3.0,
                         door_min=1.2, door_max=1.6)


def _room(w=6.0, h=4.0, inner_x=None, door=(1.0, 2.0)):
  """A hand-made layout: the outer walls of a w x h arena and, optionally, a wall on x = inner_x with a door
  spanning y in `door`."""
  T, t = 2 * SMALL.wall_thickness, SMALL.wall_thickness
  box = lambda x0, y0, x1, y1: [(x0 + x1) / 2, (y0 + y1) / 2, abs(x1 - x0) / 2, abs(y1 - y0) / 2]
  walls = [box(-T, -T, w + T, 0), box(-T, h, w + T, h + T), box(-T, 0, 0, h), box(w, 0, w + T, h)]
  mask = [True] * 4
  if inner_x is not None:
    walls += [box(inner_x - t / 2, 0, inner_x + t / 2, door[0]), box(inner_x - t / 2, door[1], inner_x + t / 2, h)]
    mask += [True, True]
  walls += [[0.0] * 4] * (SMALL.max_walls - len(walls))
  mask += [False] * (SMALL.max_walls - len(mask))
  R, T = SMALL.rooms_max, SMALL.max_tags
  return pr.Layout(arena=jnp.array([0.0, 0.0, w, h]), walls=jnp.array(walls, jnp.float32), wall_mask=jnp.array(mask),
                   rooms=jnp.zeros((R, 4)), room_mask=jnp.zeros(R, bool), doors=jnp.zeros((R - 1, 4)),
                   door_mask=jnp.zeros(R - 1, bool), door_width=jnp.zeros(R - 1), num_rooms=jnp.ones((), jnp.int32),
                   start=jnp.array([1.0, 1.0, 0.0]), goal=jnp.array([5.0, 3.0]), tag_corners=jnp.zeros((T, 4, 3)),
                   tag_normals=jnp.zeros((T, 3)), tag_mask=jnp.zeros(T, bool))


def _with_tag(lay, slot, centre, normal):
  """`lay` with a tag at `centre` (x, y, z) facing `normal` (x, y) in `slot`; corners TL, TR, BR, BL by hand."""
  n = np.array([*normal, 0.0])
  right = np.array([-n[1], n[0], 0.0])  # the right of a viewer facing the tag (looking along -n)
  up, c, s = np.array([0.0, 0.0, 0.25]), np.asarray(centre, float), 0.25
  corners = np.stack([c - s * right + up, c + s * right + up, c + s * right - up, c - s * right - up])
  return lay._replace(tag_corners=lay.tag_corners.at[slot].set(corners), tag_normals=lay.tag_normals.at[slot].set(n),
                      tag_mask=lay.tag_mask.at[slot].set(True))


@pytest.fixture(scope="module")
def env():
  return ProceduralNavEnv(ProceduralConfig(layout=SMALL, lidar=True, max_steps=50))


def test_rays_through_a_door_and_into_walls_match_the_geometry(env):
  lay = _room(inner_x=4.0, door=(1.0, 2.0))
  ray = jax.jit(env.ray_distance)
  t = SMALL.wall_thickness
  # From (1, 1.5): east through the open door to the east wall (x = 6); north to y = 4; west to x = 0.
  d = np.asarray(ray(lay, jnp.array([1.0, 1.5]), jnp.array([0.0, math.pi / 2, math.pi, -math.pi / 2])))
  np.testing.assert_allclose(d, [5.0, 2.5, 1.0, 1.5], atol=1e-5)
  # From (1, 3): east into the inner wall's face at x = 4 - t/2; at 45 degrees to the north wall (y = 4).
  d = np.asarray(ray(lay, jnp.array([1.0, 3.0]), jnp.array([0.0, math.pi / 4])))
  np.testing.assert_allclose(d, [4.0 - t / 2 - 1.0, math.sqrt(2) * 1.0], atol=1e-5)
  # Beams are those rays from the pose's heading, clipped at the range and scaled by it.
  beams = np.asarray(jax.jit(env.lidar)(jnp.array([1.0, 3.0, math.pi / 2]), lay))
  assert beams[0] == pytest.approx(1.0 / env.config.lidar_range, abs=1e-6)  # north, 1 m
  assert beams[9] == pytest.approx(1.0 / env.config.lidar_range, abs=1e-6)  # west (heading + 90 degrees), 1 m


def test_a_move_into_a_wall_is_rejected_and_the_goal_ends_the_episode(env):
  lay = _room()
  state = env.start_state(jax.random.PRNGKey(0))
  info = {**state.info, "layout": lay, "pose": jnp.array([5.6, 2.0, 0.0]), "velocity": jnp.array([1.0, 0.0])}
  state = env.observe(state.replace(info=info))
  step = jax.jit(env.step)
  nxt = step(state, jnp.array([1.0, 0.0]))  # 0.5 m east from 0.4 m before the east wall: into it
  np.testing.assert_array_equal(np.asarray(nxt.info["pose"]), np.float32([5.6, 2.0, 0.0]))  # it stays
  assert float(nxt.metrics["collision"]) == 1.0 and float(nxt.reward) == pytest.approx(-0.11)
  info = {**state.info, "pose": jnp.array([4.6, 3.0, 0.0])}  # 0.4 m west of the goal at (5, 3)
  nxt = step(env.observe(state.replace(info=info)), jnp.array([1.0, 0.0]))
  assert float(nxt.metrics["success"]) == 1.0 and float(nxt.done) == 1.0 and float(nxt.info["truncation"]) == 0
  assert float(nxt.reward) == pytest.approx(-0.01 + 1.0 - 0.2 * 1 / 50)


def test_the_progress_reward_pays_the_straight_line_progress_to_the_goal_and_nothing_against_a_wall():
  c = 0.5
  env = ProceduralNavEnv(ProceduralConfig(layout=SMALL, max_steps=50, progress_reward=c))
  state = env.start_state(jax.random.PRNGKey(0))
  info = {**state.info, "layout": _room(), "pose": jnp.array([1.0, 1.0, 0.0]), "velocity": jnp.array([1.0, 0.0])}
  state = env.observe(state.replace(info=info))
  step = jax.jit(env.step)
  nxt = step(state, jnp.array([1.0, 0.0]))  # 0.5 m east, from (1, 1) to (1.5, 1); the goal at (5, 3)
  np.testing.assert_allclose(np.asarray(nxt.info["pose"]), [1.5, 1.0, 0.0], atol=1e-6)
  progress = c * (math.hypot(4.0, 2.0) - math.hypot(3.5, 2.0))
  assert float(nxt.metrics["reward/progress"]) == pytest.approx(progress, abs=1e-6)
  assert float(nxt.reward) == pytest.approx(-0.01 + progress, abs=1e-6)
  info = {**state.info, "pose": jnp.array([5.6, 2.0, 0.0])}  # into the east wall: it stays, no progress
  nxt = step(env.observe(state.replace(info=info)), jnp.array([1.0, 0.0]))
  assert float(nxt.metrics["reward/progress"]) == 0.0 and float(nxt.reward) == pytest.approx(-0.11)
  # Over an episode the terms add up to c times (start distance - end distance): potential-based shaping.
  env = make_procedural_env(ProceduralConfig(layout=SMALL, max_steps=50, progress_reward=c))
  s = env.reset(jax.random.PRNGKey(3))
  start, goal, total = np.asarray(s.info["pose"][:2]), np.asarray(s.info["layout"].goal), 0.0
  step = jax.jit(env.step)
  for a in jax.random.uniform(jax.random.PRNGKey(4), (20, 2), minval=-1.0, maxval=1.0):
    s = step(s, a)
    assert not float(s.done)  # one episode throughout (its layout's goal is far from these 20 random steps)
    total += float(s.metrics["reward/progress"])
  end = np.asarray(s.info["pose"][:2])
  assert total == pytest.approx(c * (np.linalg.norm(start - goal) - np.linalg.norm(end - goal)), abs=1e-4)
  assert np.linalg.norm(end - start) > 0.1  # it moved
  with pytest.raises(ConfigError, match="progress-reward"):
    ProceduralConfig(layout=SMALL, progress_reward=-0.1).validate()


def test_the_observation_holds_the_goals_grid_code_and_every_reset_draws_a_layout(env):
  auto = make_procedural_env(ProceduralConfig(layout=SMALL, max_steps=5))
  reset, step = jax.jit(auto.reset), jax.jit(auto.step)
  s = reset(jax.random.PRNGKey(1))
  lay = s.info["layout"]
  cells = auto.unwrapped.cells
  np.testing.assert_allclose(np.asarray(s.obs[-72:]), np.asarray(gridcode.grid_code(lay.goal, cells)), atol=1e-6)
  np.testing.assert_allclose(np.asarray(s.obs[:72]), np.asarray(gridcode.grid_code(lay.start[:2], cells)), atol=1e-6)
  assert s.obs.shape == (auto.observation_size,) == (148,)
  for _ in range(5):  # truncated at step 5: the next state is a new episode on a new layout
    s = step(s, jnp.zeros(2))
  assert float(s.done) == 1.0 and int(s.info["steps"]) == 0
  assert not np.allclose(np.asarray(s.info["layout"].walls), np.asarray(lay.walls))
  # The terminal observation is the ended episode's: its goal's code, not the new one's.
  np.testing.assert_allclose(np.asarray(s.info["terminal_obs"][-72:]),
                             np.asarray(gridcode.grid_code(lay.goal, cells)), atol=1e-6)
  with pytest.raises(ConfigError, match="modality"):
    ProceduralNavEnv(ProceduralConfig(modality="landmarks"))


def test_a_batch_draws_layouts_only_where_episodes_ended_and_gives_the_states_of_each_env_stepped_alone():
  """`AutoReset.step_batch` (layouts drawn for the ended envs only, in chunks) against each env's own `step`
  (which draws one every step): the same states, over steps on which none, fewer than a chunk and several chunks of envs end,
  for two seeds side by side (vmap)."""
  auto = make_procedural_env(ProceduralConfig(layout=SMALL, lidar=True, max_steps=5))
  assert auto.draw_ended_only and auto.deferred().draw_ended_only and AutoReset(auto.unwrapped).draw_ended_only
  seeds, envs = 2, 16  # chunks of one env
  s = jax.vmap(jax.vmap(auto.reset))(jax.random.split(jax.random.PRNGKey(3), (seeds, envs)))
  offset = jnp.broadcast_to(jnp.arange(envs) % 3, (seeds, envs)).astype(jnp.int32)  # out of phase
  s = s.replace(info={**s.info, "steps": s.info["steps"] + offset})
  actions = jax.random.uniform(jax.random.PRNGKey(4), (8, seeds, envs, 2), minval=-1.0, maxval=1.0)

  def rollout(step):
    def body(state, a):
      nxt = jax.vmap(step)(state, a)
      return nxt, nxt
    return jax.jit(lambda s0: jax.lax.scan(body, s0, actions)[1])(s)

  batched, alone = rollout(auto.step_batch), rollout(jax.vmap(auto.step))
  ended = np.asarray(alone.done).sum(-1)  # per step and seed
  assert ended.min() == 0 and ended.max() > 2  # none, and several chunks
  # The same numbers: integers and layouts exactly, floats to XLA's fusion-order rounding (a float32 ulp).
  for (path, b), a in zip(jax.tree_util.tree_leaves_with_path(batched), jax.tree.leaves(alone)):
    if np.issubdtype(np.asarray(a).dtype, np.floating):
      np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-6, atol=1e-6, err_msg=str(path))
    else:
      np.testing.assert_array_equal(np.asarray(b), np.asarray(a), err_msg=str(path))
  assert not np.array_equal(np.asarray(alone.info["layout_id"][0]), np.asarray(alone.info["layout_id"][-1]))


def test_a_tiny_run_on_small_layouts_learns_and_a_learning_rate_of_0_does_not():
  # The position modality (the goal's position beside the agent's): one or two rooms of 6-7 m, 60 steps an
  # episode, 64 envs x 32 steps, two members of one program from the same state, learning rates 1e-3 and 0. On
  # the 2-core AMD EPYC: return -0.61 -> +0.04 (success 24 % -> 73 %) in 20 iterations, the frozen member stays
  # at -0.64 to -0.77 (the grid modality does not learn in this budget: goal-directed navigation from grid codes
  # is what issue 68's longer runs are for).
  from eden_jax.ppo.config import preset
  from eden_jax.ppo.hparams import HParams
  from eden_jax.ppo.training import Trainer

  two = pr.LayoutOptions(arena_min=6.0, arena_max=7.0, rooms_min=1, rooms_max=2, min_room_side=3.0, door_min=1.2,
                         door_max=1.6)
  env = make_procedural_env(ProceduralConfig(layout=two, max_steps=60, modality="position",
                                             position_encoding="heading"))
  cfg = preset("fast", "cpu", num_envs=64, rollout_length=32, minibatch_size=512, num_seeds=2, learning_rate=1e-3)
  tr = Trainer(env, cfg)
  ts = tr.init_seeds([0, 0])  # the same start for both members: only the learning rate differs
  hp = HParams.of(cfg, 2).replace(learning_rate=jnp.array([1e-3, 0.0]))
  returns = []
  for _ in range(2):
    ts, m = tr.run(ts, 10, hparams=hp)
    returns.append(np.asarray(m["train/episode_return"]))  # [10, members]
  early, late = returns[0][5:].mean(0), returns[-1][5:].mean(0)  # (the first iterations see only short episodes)
  assert late[0] > early[0] + 0.3, (early, late)  # the member that learns
  assert late[0] > late[1] + 0.3, (early, late)  # against the frozen one


def test_the_evaluation_references_are_the_shortest_path_into_the_goal_disc_and_the_doors_l1(env):
  # One wall at x = 3 with a door over y in [1, 2] between the start (1, 1) and the goal (5, 3): the shortest
  # path into the goal disc (radius 0.6) goes round the door's end (3, 2) widened by the agent's radius and the
  # wall's half thickness, then straight on to the disc; by hand, within the 16-connected grid's ~3 %.
  lay = _room(inner_x=3.0, door=(1.0, 2.0))
  lay = lay._replace(doors=lay.doors.at[0].set(jnp.array([2.95, 1.0, 3.05, 2.0])),
                     door_mask=lay.door_mask.at[0].set(True))
  state = env.start_state(jax.random.PRNGKey(0))
  state = state.replace(info={**state.info, "layout": lay, "start_pose": lay.start})
  ref = jax.device_get(env.references(state))
  corner = np.array([3.0, 2.0 - 0.25 - 0.05])  # the door's upper end, less the agent's radius and half a wall
  start, goal = np.array([1.0, 1.0]), np.array([5.0, 3.0])
  by_hand = np.linalg.norm(corner - start) + np.linalg.norm(goal - corner) - 0.6
  assert abs(ref["shortest_path"] - by_hand) < 0.04 * by_hand + 0.1, (ref, by_hand)
  assert ref["normalizer_l1"] == pytest.approx(abs(1.0 - 3.0) + abs(1.0 - 1.5))  # |p0 - D|_1 to the one door


def test_a_procedural_run_tests_on_held_out_goals_through_the_online_encoder_and_refuses_what_it_lacks(tmp_path):
  import json

  import eden_jax
  from eden_jax import evaluate
  from eden_jax.ppo.config import validate

  # complex_room's floorplan with the goals held out (drawn layouts: experiments/zero_shot.py's smoke), the grid
  # modality read through the online encoder, which reads the scene's tags and the velocity.
  cfg = eden_jax.preset("fast", scene="procedural", layout_scene="complex_room", modality="grid", encoder="online",
                        num_envs=8, rollout_length=8, minibatch_size=32, total_steps=128, eval_episodes=16,
                        max_steps=30, layout_resolution=0.25, run_dir=str(tmp_path / "run"))
  eden_jax.train(cfg)
  rec = json.loads((tmp_path / "run" / "eval.json").read_text())
  seed = rec["per_seed"][0]
  assert rec["scene"] == "procedural" and rec["layouts"] == "held_out goals" and rec["layout_scene"] == "complex_room"
  assert rec["code_read_by_policy"] == "online encoder" and seed["code_mse"] > 0
  assert seed["layouts"] == {"stream": "held_out", "distinct": 16}  # every test episode a goal of the test's cells
  assert 0.0 <= seed["spl"]["mean"] <= seed["success_rate"] + 1e-9
  assert sum(b["episodes"] for b in seed["success_by_shortest_path"]) == 16
  from PIL import Image

  from eden_jax import render

  gif = tmp_path / "episode.gif"  # render draws a test episode on its own layout, without OpenGL
  assert render.main([str(tmp_path / "run"), "--episodes", "1", "--size", "40", "--every", "10", "--out", str(gif)]) == 0
  with Image.open(gif) as im:
    assert im.size == (3 * 40, 40) and im.n_frames >= 1
  assert (tmp_path / "run" / "eval_trajectories.png").stat().st_size > 10_000
  again = evaluate.main([str(tmp_path / "run"), "--name", "again"])
  assert again == 0
  assert json.loads((tmp_path / "run" / "again.json").read_text())["per_seed"] == rec["per_seed"]
  for bad, says in ((dict(physics=True, layout_goal_clearance=0.3), "exceed the robot's radius"),
                    (dict(control_period=1.0), "control-period does not apply"),
                    (dict(layout_door_max=4.0), "layout-door-max"),
                    (dict(encoder="online", encoder_input="visual"), "encoder-input 'visual' reads the camera's image features"),
                    (dict(scene="open_room"), "layout-arena-max, layout-rooms-max apply to --scene procedural")):
    with pytest.raises(ConfigError, match=says):
      validate(eden_jax.preset("fast", **{"scene": "procedural", "layout_rooms_max": 3, "layout_arena_max": 10.0,
                                          **bad}))


def test_the_goal_detector_sees_the_goal_through_a_door_and_not_through_a_wall():
  # The wall at x = 3 (y in [2, 4] and [0, 1], the door between) and the goal at (5, 3); a 60-degree field of view.
  det = ProceduralNavEnv(ProceduralConfig(layout=SMALL, modality="detector"))
  lay = _room(inner_x=3.0, door=(1.0, 2.0))
  read = lambda x, y, th: np.asarray(det.detector(jnp.array([x, y, th]), lay))
  enc = lambda u: np.array([math.sin(math.pi * u / 2), math.cos(math.pi * u / 2)])
  np.testing.assert_allclose(read(4.0, 3.0, 0.0), enc(0.0), atol=1e-6)  # straight ahead
  u = -0.5 / math.tan(math.radians(30))  # 0.5 m to the right at 1 m depth: u = x / (z tan 30)
  np.testing.assert_allclose(read(4.0, 2.5, 0.0), enc(u), atol=1e-6)
  assert not read(4.0, 2.0, 0.0).any()  # 45 degrees to the right: outside the field of view
  assert not read(6.0, 3.0, 0.0).any()  # behind
  assert not read(1.0, 3.0, 0.0).any()  # behind the wall
  # From (1, 0.5) the sight line crosses x = 3 at y = 1.75, inside the door: seen, dead ahead when facing it.
  np.testing.assert_allclose(read(1.0, 0.5, math.atan2(2.5, 4.0)), enc(0.0), atol=1e-5)
  s = det.reset(jax.random.PRNGKey(3))
  assert s.obs.shape == (det.observation_size,) == (4,)


def test_the_encoders_sensors_are_the_tag_features_and_the_velocity_reading_at_every_step():
  env = make_procedural_env(ProceduralConfig(layout=SMALL, extra_sensors=("landmarks", "velocity"), max_steps=30))
  inner = env.unwrapped
  assert inner.sensors.size("landmarks") == SMALL.max_tags + 16 and inner.obs_sensors[:2] == ("grid", "head_direction")
  s = jax.jit(env.reset)(jax.random.PRNGKey(1))
  step = jax.jit(env.step)
  for t in range(40):  # across an episode's end (30 steps): the reset state's readings too
    s = step(s, jnp.array([1.0, 0.3 * math.sin(t)]))
    np.testing.assert_allclose(s.info["sensors"]["landmarks"], inner.tags(s.info["pose"], s.info["layout"]), atol=1e-6)
    np.testing.assert_array_equal(s.info["sensors"]["velocity"], s.info["measured_velocity"])
  with pytest.raises(ConfigError, match="no image sensor"):
    ProceduralNavEnv(ProceduralConfig(extra_sensors=("image",)))


def test_tag_features_are_the_projected_corners_of_the_tag_in_view_and_walls_hide_tags():
  # The 6 x 4 room with its wall at x = 3 (door y in [1, 2]); tag 5 on the east wall's face (x = 5.99, facing -x),
  # tag 9 on the west wall's (x = 0.01, facing +x); the camera 0.6 m up, 60 degrees. By hand: a corner d = p - cam
  # seen from (4, 2) facing +x is at u = -d_y / (d_x tan 30), v = d_z / (d_x tan 30).
  env = ProceduralNavEnv(ProceduralConfig(layout=SMALL))
  lay = _with_tag(_with_tag(_room(inner_x=3.0, door=(1.0, 2.0)), 5, (5.99, 2.0, 1.0), (-1.0, 0.0)), 9,
                  (0.01, 3.0, 1.0), (1.0, 0.0))
  read = lambda lay, x, y, th: np.asarray(env.tags(jnp.array([x, y, th]), lay))
  T, tan = SMALL.max_tags, math.tan(math.radians(30))
  cam = np.array([4.0, 2.0, 0.6])
  corners = np.array([[5.99, 2.25, 1.25], [5.99, 1.75, 1.25], [5.99, 1.75, 0.75], [5.99, 2.25, 0.75]]) - cam
  uv = np.stack([-corners[:, 1], corners[:, 2]], -1) / (corners[:, :1] * tan)
  c = np.clip(uv.reshape(-1), -1, 1)
  want = np.concatenate([np.eye(T)[5], np.sin(np.pi * c / 2), np.cos(np.pi * c / 2)])
  np.testing.assert_allclose(read(lay, 4.0, 2.0, 0.0), want, atol=1e-5)
  assert not read(lay, 4.0, 2.0, math.pi).any()  # facing west: tag 9 is behind the wall at x = 3, tag 5 behind
  got = read(lay, 2.0, 3.0, math.pi)  # west of the wall, facing tag 9 two metres away: seen, centred
  assert got[9] == 1.0 and got[:T].sum() == 1.0
  np.testing.assert_allclose(got[T:T + 8][[0, 2]], -got[T:T + 8][[2, 0]], atol=1e-6)  # TL and TR mirror in u
  back = lay._replace(tag_normals=lay.tag_normals.at[5].set(jnp.array([1.0, 0.0, 0.0])))
  assert not read(back, 4.0, 2.0, 0.0).any()  # a tag facing away is not seen


def _column(img, col=None):
  """The image's centre column (or `col`) as rows of RGB."""
  return np.asarray(img)[:, img.shape[1] // 2 if col is None else col].astype(int)


def test_the_camera_sees_walls_tags_and_the_goal_cube_where_the_geometry_puts_them():
  # A 6 x 4 m room with a wall on x = 4 (4 +- 0.05, the door at y in [1, 2]) and the goal cube at (5, 3) (0.5 m);
  # the camera 0.6 m up, 60 degrees: pixel row i of 32 looks at height z = 0.6 + t v tan 30 at depth t, with
  # v = 1 - (2 i + 1) / 32. A face seen along x is shaded 0.75, a top face 0.9, the ceiling 0.9 grey.
  cam = ProceduralNavEnv(ProceduralConfig(layout=SMALL, modality="image", image_size=32))
  lay = _with_tag(_room(inner_x=4.0, door=(1.0, 2.0)), 0, (3.94, 3.0, 1.0), (-1.0, 0.0))
  render = jax.jit(cam.image)
  v = 1 - (2 * np.arange(32) + 1) / 32
  tan = math.tan(math.radians(30))
  rgb = lambda c, shade: np.round(np.asarray(c) * shade * 255).astype(int)
  wall, goal = rgb((0.75, 0.72, 0.65), 0.75), rgb((0.1, 0.2, 0.9), 0.75)
  tag = rgb(pr.tag_palette(1)[0], 0.75)
  floor, ceiling = rgb((0.35, 0.35, 0.38), 1.0), rgb((0.9, 0.9, 0.9), 1.0)
  # From (1, 3) facing east: the wall's face at x = 3.95, the tag's at 3.94 (z in [0.75, 1.25]).
  col = _column(render(jnp.array([1.0, 3.0, 0.0]), lay))
  z_wall, z_tag = 0.6 + 2.95 * v * tan, 0.6 + 2.94 * v * tan
  for i in range(32):
    want = (tag if 0.75 <= z_tag[i] <= 1.25 else wall if 0.0 <= z_wall[i] <= 1.5
            else ceiling if v[i] > 0 else floor)
    np.testing.assert_allclose(col[i], want, atol=1, err_msg=f"row {i}")
  assert sum((np.abs(col - tag) <= 1).all(-1)) >= 4
  # From (4.5, 3) facing east: the cube's west face at t = 0.25 (z in [0, 0.5]), its top (z = 0.5) out to t = 0.75,
  # then the east wall at x = 6 (t = 1.5) up to the top row.
  col = _column(render(jnp.array([4.5, 3.0, 0.0]), lay))
  for i in range(32):
    z_face = 0.6 + 0.25 * v[i] * tan
    t_top = -0.1 / (v[i] * tan) if v[i] < 0 else np.inf  # where the ray comes down to the cube's top
    want = goal if 0.0 <= z_face <= 0.5 else rgb((0.1, 0.2, 0.9), 0.9) if t_top <= 0.75 else wall
    np.testing.assert_allclose(col[i], want, atol=1, err_msg=f"row {i}")
  # Through the door, from (1, 1.5) facing east: no wall until the outer one at x = 6 (t = 5).
  col = _column(render(jnp.array([1.0, 1.5, 0.0]), lay))
  z_far = 0.6 + 5.0 * v * tan
  for i in range(32):
    want = wall if 0.0 <= z_far[i] <= 1.5 else ceiling if v[i] > 0 else floor
    np.testing.assert_allclose(col[i], want, atol=1, err_msg=f"row {i}")


def test_the_image_modality_observes_the_camera_and_the_velocity_and_defers_the_terminal_image():
  env = make_procedural_env(ProceduralConfig(layout=SMALL, modality="image", image_size=36, max_steps=4))
  inner = env.unwrapped
  assert inner.observation_size == {"image": (36, 36, 3), "vector": 2}
  image = jax.jit(inner.image)
  s = jax.jit(env.reset)(jax.random.PRNGKey(0))
  assert s.obs["image"].dtype == jnp.uint8 and s.obs["image"].shape == (36, 36, 3)
  np.testing.assert_array_equal(s.obs["image"], image(s.info["pose"], s.info["layout"]))
  deferred = env.deferred()
  step = jax.jit(deferred.step)
  lay = s.info["layout"]
  for _ in range(4):  # truncated at step 4: the terminal image is the ended episode's, on its layout
    s = step(s, jnp.array([1.0, 0.5]))
  assert float(s.done) == 1.0
  ended = s.info["ended"]
  terminal = jax.jit(deferred.terminal_observation)(ended)
  np.testing.assert_array_equal(terminal["image"], image(ended["pose"], lay))
  assert not np.array_equal(terminal["image"], s.obs["image"])  # the new episode's, on a new layout
  np.testing.assert_array_equal(s.obs["image"], image(s.info["pose"], s.info["layout"]))


def test_the_physics_tier_stops_the_base_at_each_envs_own_walls():
  # One MJX model, each env's walls placed into it: two envs side by side in one vmapped program, the inner wall at
  # x = 3 in one and x = 4 in the other (4 cm thick... 0.1 m: faces at x - 0.05), the door away from the robot's
  # lane (y in [3, 3.9]). Driven east at full speed from (1, 1), the Jackal's front (0.254 m ahead of its centre)
  # stops at the face: its centre at x - 0.05 - 0.254.
  from eden_jax.envs.physics import RobotConfig
  from eden_jax.envs.procedural_env import ProceduralPhysicsNavEnv

  env = ProceduralPhysicsNavEnv(ProceduralConfig(layout=SMALL, max_steps=200), RobotConfig())
  layouts = [_room(inner_x=x, door=(3.0, 3.9)) for x in (3.0, 4.0)]
  batch = jax.tree.map(lambda *a: jnp.stack(a), *layouts)

  @jax.jit
  @jax.vmap
  def drive(layout):
    s = env.start_state(jax.random.PRNGKey(0))
    s = s.replace(info={**s.info, "layout": layout, "pose": jnp.array([1.0, 1.0, 0.0])})

    def step(s, _):
      s = env.transition(s, jnp.array([1.0, 0.0]))
      return s, (s.metrics["collision"], s.info["pose"][0])

    return jax.lax.scan(step, s, None, length=80)[1]

  hits, xs = drive(batch)
  np.testing.assert_allclose(np.asarray(xs[:, -1]), [3.0 - 0.05 - 0.254, 4.0 - 0.05 - 0.254], atol=5e-3)
  assert np.diff(np.asarray(xs), axis=1).min() > -0.02, np.diff(np.asarray(xs), axis=1).min()  # no rebound beyond 2 cm
  first = np.argmax(np.asarray(hits) > 0, axis=1)
  assert np.asarray(hits).any(axis=1).all() and first[0] < first[1]  # the nearer wall is met first
  assert float(xs[1, first[0]]) < 3.0  # while the other env's base is still short of x = 3 (its lane is free)
  held_out = env.with_layout_stream("held_out")  # the zero-shot test runs on the same tier, the same robot
  assert type(held_out) is ProceduralPhysicsNavEnv and held_out.robot == env.robot
  assert held_out.config.layout_stream == "held_out"


def test_a_state_carries_the_tags_only_where_a_sensor_reads_them_and_steps_the_same_without():
  grid = make_procedural_env(ProceduralConfig(layout=SMALL, max_steps=30))
  carried = make_procedural_env(ProceduralConfig(layout=SMALL, max_steps=30))
  carried.unwrapped.reads_tags = True  # the same env, its tags carried as the camera's or the encoder's would be
  assert not grid.unwrapped.reads_tags
  assert make_procedural_env(ProceduralConfig(layout=SMALL, extra_sensors=("landmarks",))).unwrapped.reads_tags
  assert make_procedural_env(ProceduralConfig(layout=SMALL, modality="image")).unwrapped.reads_tags
  keys = jax.random.split(jax.random.PRNGKey(5), 4)
  actions = jax.random.uniform(jax.random.PRNGKey(6), (40, 4, 2), minval=-1.0, maxval=1.0)

  def run(env):
    def body(s, a):
      s = env.step_batch(s, a)
      return s, (s.obs, s.info["pose"], s.done)
    s0 = jax.vmap(env.reset)(keys)
    return s0, jax.lax.scan(body, s0, actions)[1]

  (s_grid, out_grid), (s_tags, out_tags) = jax.jit(lambda: run(grid))(), jax.jit(lambda: run(carried))()
  assert s_grid.info["layout"].tag_mask.shape == (4, 1) and not bool(s_grid.info["layout"].tag_mask.any())
  assert s_tags.info["layout"].tag_mask.shape == (4, SMALL.max_tags) and bool(s_tags.info["layout"].tag_mask.any())
  assert float(out_grid[2].sum()) >= 1  # an episode ended within the 40 steps: the resets are compared too
  np.testing.assert_array_equal(np.asarray(out_grid[2]), np.asarray(out_tags[2]))  # the same episodes end
  for a, b in zip(out_grid[:2], out_tags[:2]):  # floats within 1e-6: two programs, XLA's fusion order (1 ulp)
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1e-6)
  # The whole layout comes back from its id, tags included: the one the tags-carrying state holds.
  whole = jax.vmap(grid.unwrapped.drawn_layout)(s_grid.info["layout_id"])
  for a, b in zip(whole, s_tags.info["layout"]):
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1e-6)  # masks exactly, floats to 1 ulp


def test_the_top_view_draws_the_walls_the_goal_and_the_agent_where_they_are():
  from eden_jax.envs.frames import LayoutFrameRenderer

  env = ProceduralNavEnv(ProceduralConfig(layout=SMALL))
  lay = jax.tree.map(np.asarray, _room(inner_x=4.0, door=(1.0, 2.0)))
  top = LayoutFrameRenderer(env, size=140).top(np.array([2.0, 1.0, 0.0]), lay)
  # The view spans the 6 x 4 m arena with 0.5 m of margin: 7 m over 140 pixels, 20 a metre, y up.
  at = lambda x, y: top[139 - int((y + 0.5) * 20), int((x + 0.5) * 20)].astype(int)
  np.testing.assert_array_equal(at(4.0, 3.0), np.round(np.array([0.75, 0.72, 0.65]) * 255))  # the inner wall
  np.testing.assert_array_equal(at(4.0, 1.5), np.round(np.array([0.35, 0.35, 0.38]) * 255))  # its door: floor
  np.testing.assert_array_equal(at(5.0, 3.0), np.round((np.array([0.1, 0.2, 0.9]) * 0.6 + 0.14) * 255))  # goal
  np.testing.assert_array_equal(at(1.9, 1.0), np.round(np.array([0.9, 0.1, 0.1]) * 255))  # the agent, behind its
  np.testing.assert_array_equal(at(2.3, 1.0), [255, 255, 255])  # heading (east)
  np.testing.assert_array_equal(at(6.1, 2.0), np.round(np.array([0.75, 0.72, 0.65]) * 255))  # the east wall
