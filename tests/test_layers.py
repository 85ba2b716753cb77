"""The layers import downward only: import-linter's contract in pyproject.toml holds for the package, and it does
catch an upward import (an env module that reaches up into PPO)."""

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LINT = [sys.executable, "-c", "import sys; from importlinter.cli import lint_imports_command; "
        "sys.exit(lint_imports_command())"]


def _lint(cwd: Path) -> subprocess.CompletedProcess:
  return subprocess.run(LINT, cwd=cwd, capture_output=True, text=True, env={"PYTHONPATH": str(cwd), "PATH": ""})


def test_the_package_keeps_its_layers():
  out = _lint(ROOT)
  assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]
  assert "2 kept, 0 broken" in out.stdout  # the layers, and the robot's controller standing alone


def test_an_upward_import_breaks_the_contract(tmp_path):
  shutil.copytree(ROOT / "eden_jax", tmp_path / "eden_jax", ignore=shutil.ignore_patterns("__pycache__"))
  shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
  raycast = tmp_path / "eden_jax" / "envs" / "raycast.py"
  raycast.write_text(raycast.read_text() + "\nfrom eden_jax.ppo import losses  # noqa\n")
  out = _lint(tmp_path)
  assert out.returncode == 1 and "BROKEN" in out.stdout
  assert "eden_jax.envs.raycast -> eden_jax.ppo.losses" in out.stdout


def test_the_controller_importing_the_library_breaks_its_contract(tmp_path):
  shutil.copytree(ROOT / "eden_jax", tmp_path / "eden_jax", ignore=shutil.ignore_patterns("__pycache__"))
  shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
  deploy = tmp_path / "eden_jax" / "deploy.py"
  deploy.write_text(deploy.read_text() + "\nfrom eden_jax.envs import motion  # noqa\n")
  out = _lint(tmp_path)
  assert out.returncode == 1 and "BROKEN" in out.stdout and "eden_jax.deploy -> eden_jax.envs" in out.stdout
