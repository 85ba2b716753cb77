"""Where the training program's time goes on a device: a JSON record read from a jax.profiler trace.

    python tools/profile_train.py --scene complex_room --modality grid --iterations 10 --out X.json

Builds the fast preset's trainer for one seed as `python -m eden_jax.bench train` does, compiles the program of
`--iterations` iterations, warms it up, then traces `--repeats` calls (`jax.profiler.trace` with its perfetto
JSON) and reads the device's part of the trace:

- per call: wall seconds and kernels launched;
- the device's busy seconds over the traced calls (the union of the kernel intervals on its streams) against
  their wall seconds: near 1 the program is bound by its kernels' own work; far below, by what lies between
  them (launch latency, the host, short kernels waiting on each other);
- the kernels by total time (name, count, seconds, mean microseconds), the top `--top`, and the time and count
  by the length of a kernel (< 5 us, 5-20, 20-100, >= 100 us).

The fast preset's one-seed figure (bench train: 8.97 M env steps/s on an H100, its networks at 4 % of the
default-precision matmul rate) asks which of these it is. On a CPU the trace holds no device streams (XLA's CPU
runtime runs on host threads), nor on a GPU whose CUPTI library did not load; the record then says so and keeps
the wall figures. jax's own profiler and trace format are used as they are; only the summary (which xprof's
viewer shows but does not write as JSON) is computed here.
"""

from __future__ import annotations

import argparse
import collections
import gzip
import json
import sys
import tempfile
import time
from pathlib import Path

BANDS_US = ((0, 5), (5, 20), (20, 100), (100, float("inf")))


def device_summary(trace: dict | list, top: int = 30) -> dict:
  """The device part of a Chrome/perfetto trace (`traceEvents` of complete 'X' events, microseconds): the
  processes named "/device:..." and, among their threads, those whose name holds "Stream" where any does (other
  device lines, such as per-op summaries, repeat the streams' time). Returns {"device_threads", "kernels",
  "busy_us", "span_us", "by_name" (top `top`), "by_length"}; {"device_threads": []} when the trace has none."""
  events = trace["traceEvents"] if isinstance(trace, dict) else trace
  procs, threads = {}, {}
  for e in events:
    if e.get("ph") == "M" and e.get("name") == "process_name":
      procs[e["pid"]] = e["args"]["name"]
    elif e.get("ph") == "M" and e.get("name") == "thread_name":
      threads[(e["pid"], e["tid"])] = e["args"]["name"]
  device = {p for p, n in procs.items() if n.startswith("/device:")}
  lines = {k: v for k, v in threads.items() if k[0] in device}
  streams = {k for k, v in lines.items() if "Stream" in v} or set(lines)
  kernels = [e for e in events if e.get("ph") == "X" and (e.get("pid"), e.get("tid")) in streams and e.get("dur")]
  if not kernels:
    return {"device_threads": sorted(lines[k] for k in streams)}
  spans = sorted((float(e["ts"]), float(e["ts"]) + float(e["dur"])) for e in kernels)
  busy, (lo, hi) = 0.0, spans[0]
  for a, b in spans[1:]:  # the union of the intervals: overlapping kernels (several streams) counted once
    if a > hi:
      busy, lo, hi = busy + hi - lo, a, b
    else:
      hi = max(hi, b)
  busy += hi - lo
  by = collections.defaultdict(lambda: [0, 0.0])
  for e in kernels:
    by[e["name"]][0] += 1
    by[e["name"]][1] += float(e["dur"])
  ranked = sorted(by.items(), key=lambda kv: -kv[1][1])[:top]
  lengths = []
  for a, b in BANDS_US:
    durs = [float(e["dur"]) for e in kernels if a <= float(e["dur"]) < b]
    lengths.append({"from_us": a, "to_us": None if b == float("inf") else b, "kernels": len(durs),
                    "seconds": sum(durs) / 1e6})
  return {"device_threads": sorted(lines[k] for k in streams), "kernels": len(kernels), "busy_us": busy,
          "span_us": spans[-1][1] - spans[0][0],
          "by_name": [{"name": n, "count": c, "seconds": t / 1e6, "mean_us": t / c} for n, (c, t) in ranked],
          "by_length": lengths}


def read_trace(trace_dir: Path) -> dict:
  """The perfetto JSON `jax.profiler.trace(..., create_perfetto_trace=True)` wrote under `trace_dir`."""
  found = sorted(trace_dir.rglob("perfetto_trace.json.gz"))
  if not found:
    raise SystemExit(f"no perfetto_trace.json.gz under {trace_dir}: the profiler wrote no trace")
  return json.loads(gzip.decompress(found[-1].read_bytes()))


def profile(scene: str, modality: str, iterations: int, repeats: int, top: int, trace_dir: Path) -> dict:
  import jax

  from eden_jax.bench import _device_record, train_config
  from eden_jax.ppo.build import build_trainer

  # bench train's own config (the backend's size of the preset): a profile of another size explains nothing
  cfg = train_config("fast", scene, modality, 1, iterations, {})
  tr = build_trainer(cfg)
  ts = tr.init_seeds([cfg.ppo.seed])
  compile_s = tr.compile(ts, iterations)
  ts, m = tr.run(ts, iterations)  # warm-up: the first call's allocations stay out of the trace
  jax.block_until_ready(m)
  walls = []
  with jax.profiler.trace(str(trace_dir), create_perfetto_trace=True):
    for _ in range(repeats):
      t0 = time.perf_counter()
      ts, m = tr.run(ts, iterations)
      jax.block_until_ready(m)
      walls.append(time.perf_counter() - t0)
  dev = device_summary(read_trace(trace_dir), top)
  steps = iterations * cfg.ppo.batch_size
  rec = {**_device_record(), "bench": "profile_train", "preset": "fast", "scene": scene, "modality": modality,
         "num_seeds": 1, "config": cfg.flat(), "iterations_per_call": iterations, "env_steps_per_call": steps,
         "repeats": repeats,
         "compile_s": compile_s, "call_seconds": walls,
         "env_steps_per_s": steps / sorted(walls)[len(walls) // 2], "device_trace": dev}
  if "busy_us" in dev:
    wall_us = sum(walls) * 1e6
    rec.update(kernels_per_call=dev["kernels"] / repeats, kernels_per_iteration=dev["kernels"] / repeats / iterations,
               device_busy_fraction=dev["busy_us"] / wall_us,
               mean_kernel_us=dev["busy_us"] / dev["kernels"])
  else:
    rec["note"] = ("the trace holds no device streams (a CPU backend runs XLA on host threads; on a GPU, CUPTI "
                   "did not load): wall figures only")
  return rec


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--scene", default="complex_room")
  p.add_argument("--modality", default="grid")
  p.add_argument("--iterations", type=int, default=10, help="PPO iterations per traced call")
  p.add_argument("--repeats", type=int, default=3, help="traced calls")
  p.add_argument("--top", type=int, default=30, help="kernels listed by total time")
  p.add_argument("--trace-dir", type=Path, default=None, help="keep the trace here (default: a temporary folder)")
  p.add_argument("--out", type=Path, required=True)
  args = p.parse_args(argv)
  if min(args.iterations, args.repeats, args.top) < 1:
    p.error("--iterations, --repeats and --top must be positive")
  with tempfile.TemporaryDirectory() as tmp:
    rec = profile(args.scene, args.modality, args.iterations, args.repeats, args.top, args.trace_dir or Path(tmp))
  args.out.parent.mkdir(parents=True, exist_ok=True)
  args.out.write_text(json.dumps(rec, indent=1) + "\n")
  if "device_busy_fraction" in rec:
    print(f"{rec['device']}: {rec['env_steps_per_s']:,.0f} env steps/s; {rec['kernels_per_iteration']:,.0f} kernels an "
          f"iteration, {rec['mean_kernel_us']:.1f} us each on average; the device busy "
          f"{rec['device_busy_fraction']:.0%} of the wall time")
  else:
    print(f"{rec['device']}: {rec['env_steps_per_s']:,.0f} env steps/s; {rec['note']}")
  print(f"wrote {args.out}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
