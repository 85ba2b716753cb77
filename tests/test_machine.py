"""The CPU model that benchmark records and a run's devices.jsonl name, read from /proc/cpuinfo's text."""

import platform

from eden_jax import bench, machine

CPUINFO = """processor\t: 0
vendor_id\t: AuthenticAMD
model name\t: AMD EPYC   7B13 64-Core Processor
flags\t\t: fpu vme

processor\t: 1
model name\t: Something Else
"""


def test_the_first_model_name_line_names_the_cpu():
  assert machine.cpu_model(CPUINFO) == "AMD EPYC 7B13 64-Core Processor"


def test_without_a_model_name_it_asks_platform_and_says_none_if_that_is_empty(monkeypatch):
  monkeypatch.setattr(platform, "processor", lambda: "arm")
  assert machine.cpu_model("processor\t: 0\nmodel name\t:   \n") == "arm"
  monkeypatch.setattr(platform, "processor", lambda: "")
  assert machine.cpu_model("processor\t: 0\n") is None


def test_benchmark_records_name_this_machines_cpu():
  assert bench._device_record()["cpu_model"] == machine.cpu_model()
