"""The exploration notebooks run top to bottom (executed with nbclient, as stored: without outputs) and show what
they say they show: the texts their cells print and the figures they draw."""

import math
import re
from pathlib import Path

import pytest
from conftest import o3_env

nbformat = pytest.importorskip("nbformat", reason="the dev extras (nbformat, nbclient, ipykernel) run the notebooks")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = sorted((Path(__file__).parent.parent / "notebooks").glob("*.ipynb"))


def test_there_are_three_notebooks_stored_without_outputs():
  assert [p.name[:2] for p in NOTEBOOKS] == ["1_", "2_", "3_"]
  for path in NOTEBOOKS:
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
      if cell.cell_type == "code":
        assert not cell.outputs and cell.execution_count is None, f"{path.name}: stored with outputs"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs_top_to_bottom(path, tmp_path):
  nb = nbformat.read(path, as_version=4)
  client = nbclient.NotebookClient(nb, timeout=900, kernel_name="python3",
                                   resources={"metadata": {"path": str(tmp_path)}})
  # The kernel at -O3 (conftest.o3_env): the notebooks train, which the suite's -O0 would slow (+25 s in all).
  client.execute(env=o3_env())  # raises CellExecutionError naming the cell that failed
  cells = [c for c in nb.cells if c.cell_type == "code"]
  texts = ["".join(o.get("text", "") for o in c.outputs if o.output_type == "stream") for c in cells]
  images = sum(1 for c in cells for o in c.outputs if "image/png" in o.get("data", {}))
  want_images, checks = EXPECTED[path.stem]
  assert images >= want_images, f"{path.name}: {images} figures shown, expected {want_images} or more"
  for cell, pattern, check in checks:
    m = re.search(pattern, texts[cell])
    assert m, f"{path.name}: code cell {cell} printed {texts[cell][-400:]!r}, not {pattern!r}"
    assert check(*m.groups()), f"{path.name}: code cell {cell}: {m.group(0)!r} is out of range"


_pct = lambda x: 0.0 <= float(x) <= 100.0
_finite = lambda *xs: all(math.isfinite(float(x)) for x in xs)
# {notebook: (figures at least, [(code cell, what it prints, a check of the numbers in it)])}
EXPECTED = {
    "1_environment_and_sensors": (0, [  # its figures are plt.show(), which shows nothing outside a notebook UI
        (0, r"\[.*'complex_room'.*'open_room'.*\]", lambda: True),
        (4, r"obs \((\d+), (\d+)\) collisions in the last step: (\d+)",
         lambda envs, size, col: int(envs) == 256 and int(size) > 70 and 0 <= int(col) <= 256)]),
    "2_grid_code_and_encoder": (3, [
        (3, r"'code_mse': {n}, 'median_position_error_m_all_steps': {n}, 'gridness_fraction_within_0.2': {n}"
            .format(n=r"(?:np\.float\d+\()?([-\d.e]+|nan)\)?"), lambda mse, err, frac: _finite(mse, err, frac)
         and float(mse) >= 0 and float(err) >= 0 and 0 <= float(frac) <= 1)]),
    "3_train_and_evaluate": (1, [
        (0, r"([\d,]+) steps: training success", lambda steps: int(steps.replace(",", "")) > 0),
        (1, r"success ([\d.]+)% of (\d+), SPL ([\d.]+)", lambda s, n, spl: _pct(s) and int(n) == 200
         and 0 <= float(spl) <= 1),
        (2, r"(\d+) steps, reached the goal: (True|False)", lambda steps, ok: int(steps) >= 1),
        (2, r"success on 200 other starts: ([\d.]+)%", _pct)]),
}
