"""Drive an exported policy without JAX: `Controller(export_dir)` needs numpy and onnxruntime only.

    from eden_jax.deploy import Controller
    ctl = Controller("runs/complex_room-grid/export")   # python -m eden_jax.export RUN_DIR wrote it
    ctl.reset(start_pose=(x, y, theta))                  # the start pose: an online encoder's initial carry
    v, w = ctl.step({"velocity": (v_odom, w_odom), "landmarks": tag_features})   # m/s and rad/s in and out

`step(sensors)` takes what the robot measures, by the observation's parts in the model card
(``model_card.json``): ``velocity`` always (odometry: forward speed in m/s, yaw rate in rad/s); ``pose`` (x, y,
theta in the scene's frame) where the policy reads the pose's code; ``landmarks`` (the tag features) for an
online-encoder run; ``detector`` (the goal's normalized image x u in [-1, 1], or None when not seen); ``lidar``
(ranges in metres); ``image`` (uint8 [S, S, 3]). It runs the encoder's step (its LSTM carry kept here), the
policy (its carry too, for the recurrent one) and the paper's motion scheme: v <- clip(v + beta a, -1, 1), and
returns the command (v_max v, w_max w). A missing field, a wrong shape or a non-finite value is a
`ControllerError` naming it.

Nothing here imports jax, flax or mujoco (a test runs it with them blocked): a robot's computer needs only
``pip install numpy onnxruntime``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np


class ControllerError(ValueError):
  """Sensors the exported policy cannot read, or an export folder it cannot load; the message names the field."""


class Controller:
  """The exported run in `export_dir` (`eden_jax.export`), for one robot."""

  def __init__(self, export_dir: str | Path, providers: tuple[str, ...] = ("CPUExecutionProvider",)):
    import onnxruntime as ort

    d = Path(export_dir)
    try:
      self.card = json.loads((d / "model_card.json").read_text())
    except (OSError, ValueError) as e:
      raise ControllerError(f"{d} holds no readable model_card.json ({e}); run python -m eden_jax.export RUN_DIR") \
          from None
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1  # one small graph a step: threads only add latency
    opts.log_severity_level = 3  # errors only: not its notes on constants the exporter left unused
    self._sessions = {name: ort.InferenceSession(str(d / f), opts, providers=list(providers))
                      for name, f in self.card["files"].items()}
    self.parts = [p["name"] for p in self.card["observation"]]
    self.sizes = {p["name"]: p["size"] for p in self.card["observation"]}
    m = self.card["motion"]
    self._beta = np.asarray(m["beta"], np.float32)
    self._limits = np.asarray([m["v_max_m_per_s"], m["w_max_rad_per_s"]], np.float32)
    self.encoder = self.card["encoder"]
    if self.encoder is None:
      self.reset()
    else:  # the encoder's carry starts from the start pose's code: reset(start_pose=...) before the first step
      self._encoder_carry = None

  # -- the episode -----------------------------------------------------------------------------

  def reset(self, start_pose=None) -> None:
    """A new episode: velocity zero, the policy's carry zero, the encoder's carry the paper's initial one from
    the start pose's code (`start_pose` x, y, theta is needed for an online-encoder run)."""
    self.velocity = np.zeros(2, np.float32)
    shapes = self.card["policy_carry_shapes"]
    self._policy_carry = None if shapes is None else [np.zeros(s, np.float32) for s in shapes]
    self._start = np.ones(1, np.float32)
    self._encoder_carry = None
    if self.encoder is not None:
      if start_pose is None:
        raise ControllerError("reset needs start_pose (x, y, theta): the encoder starts from the start pose's code")
      code = self._pose_features(self._array("start_pose", start_pose, (3,)))
      c, h = self._sessions["encoder_reset"].run(None, {"code": code[None]})
      self._encoder_carry = (c, h)

  def step(self, sensors: dict) -> tuple[float, float]:
    """The command (v in m/s, w in rad/s) for this control period, from the robot's `sensors` (module doc)."""
    action = self.action(sensors)
    self.velocity = np.clip(self.velocity + self._beta * action, -1.0, 1.0)
    v, w = self.velocity * self._limits
    return float(v), float(w)

  def action(self, sensors: dict) -> np.ndarray:
    """The policy's action (2,) in [-1, 1] for `sensors` (the encoder's and the policy's carries move on)."""
    if not isinstance(sensors, dict):
      raise ControllerError(f"sensors must be a dict of readings, got {type(sensors).__name__}")
    parts = {"velocity": self._array("velocity", sensors.get("velocity"), (2,)) / self._limits}
    pose_parts = [p for p in self.card["pose_parts"] if p in self.parts]
    if self.encoder is not None:
      if self._encoder_carry is None:
        raise ControllerError("call reset(start_pose=(x, y, theta)) first: the encoder starts from the start pose's "
                              "code")
      x = np.concatenate([parts["velocity"] if n == "velocity" else
                          self._array(n, sensors.get(n), (self.encoder["input_size"] - 2,))
                          for n in self.encoder["inputs"]])
      code, c, h = self._sessions["encoder_step"].run(None, {"inputs": x[None], "c": self._encoder_carry[0],
                                                             "h": self._encoder_carry[1]})
      self._encoder_carry = (c, h)
      parts["grid"], parts["head_direction"] = code[0, :self.sizes["grid"]], code[0, self.sizes["grid"]:]
    elif pose_parts:
      feats = self._pose_features(self._array("pose", sensors.get("pose"), (3,)))
      at = 0
      for p in pose_parts:
        parts[p], at = feats[at:at + self.sizes[p]], at + self.sizes[p]
    if "detector" in self.parts:
      parts["detector"] = self._detector(sensors)
    if "lidar" in self.parts:
      ranges = self._array("lidar", sensors.get("lidar"), (self.sizes["lidar"],))
      parts["lidar"] = np.minimum(ranges, self.card["lidar_range_m"]) / self.card["lidar_range_m"]
    vector = np.concatenate([parts[p] for p in self.parts if p != "image"]).astype(np.float32)[None]
    if self.card["image_shape"] is not None:
      image = np.asarray(sensors.get("image")) if sensors.get("image") is not None else None
      if image is None:
        raise ControllerError("sensors has no 'image': this policy reads the camera (uint8 [S, S, 3])")
      if image.shape != tuple(self.card["image_shape"]) or image.dtype != np.uint8:
        raise ControllerError(f"sensors['image'] must be uint8 {tuple(self.card['image_shape'])}, got "
                              f"{image.dtype} {image.shape}")
      return self._sessions["policy"].run(None, {"image": image[None], "vector": vector})[0][0]
    if self._policy_carry is not None:
      feeds = {"observation": vector, "start": self._start,
               **{f"carry_{i}": c for i, c in enumerate(self._policy_carry)}}
      action, *self._policy_carry = self._sessions["policy"].run(None, feeds)
      self._start = np.zeros(1, np.float32)
      return action[0]
    return self._sessions["policy"].run(None, {"observation": vector})[0][0]

  # -- readings ----------------------------------------------------------------------------------

  def _pose_features(self, pose: np.ndarray) -> np.ndarray:
    return self._sessions["pose_features"].run(None, {"pose": pose.astype(np.float32)})[0]

  def _detector(self, sensors: dict) -> np.ndarray:
    if "detector" not in sensors:
      raise ControllerError("sensors has no 'detector': the goal's normalized image x u in [-1, 1], or None when "
                            "the goal is not seen")
    u = sensors["detector"]
    if u is None:
      return np.zeros(2, np.float32)
    u = float(self._array("detector", u, ()))
    if abs(u) > 1.0:
      raise ControllerError(f"sensors['detector'] u = {u} lies outside the image's [-1, 1]")
    return np.array([math.sin(math.pi * u / 2), math.cos(math.pi * u / 2)], np.float32)

  @staticmethod
  def _array(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    if value is None:
      raise ControllerError(f"sensors has no {name!r} (shape {shape}) and this policy reads it")
    try:
      a = np.asarray(value, np.float32)
    except (TypeError, ValueError):
      raise ControllerError(f"sensors[{name!r}] is not numeric: {value!r}") from None
    if a.shape != shape:
      raise ControllerError(f"sensors[{name!r}] must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
      raise ControllerError(f"sensors[{name!r}] holds a non-finite value: {a}")
    return a
