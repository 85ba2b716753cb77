"""experiments/unpack_archived.sh: which version of a run archive it restores from a git repository."""

import pathlib
import subprocess
import tarfile

import pytest

SCRIPT = pathlib.Path(__file__).resolve().parents[1] / "experiments" / "unpack_archived.sh"


def _git(repo, *args):
    subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True)


def _archive(repo, piece):
    """A run archive (experiments/runs/r.tgz) holding r/piece.txt with the piece number."""
    src = repo / "src" / "r"
    src.mkdir(parents=True, exist_ok=True)
    (src / "piece.txt").write_text(str(piece))
    dest = repo / "experiments" / "runs" / "r.tgz"
    dest.parent.mkdir(parents=True, exist_ok=True)
    with tarfile.open(dest, "w:gz") as tar:
        tar.add(src, arcname="r")


def _unpack(repo, cwd="."):
    work = repo / "work"
    subprocess.run(["rm", "-rf", str(work)], check=True)
    rel = "experiments/runs/r.tgz" if cwd == "." else "runs/r.tgz"
    out = subprocess.run(["bash", "-c", f'source "{SCRIPT}"; unpack_archived {rel} "{work}"'],
                         cwd=repo / cwd, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    marker = work / "r" / "piece.txt"
    return int(marker.read_text()) if marker.exists() else None


@pytest.fixture
def repo(tmp_path):
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "config", "user.email", "t@t")
    _git(tmp_path, "config", "user.name", "t")
    (tmp_path / "experiments").mkdir()
    (tmp_path / "README").write_text("x")
    _git(tmp_path, "add", "README")
    _git(tmp_path, "commit", "-qm", "start")
    return tmp_path


def test_restores_the_newest_piece_from_history(repo):
    assert _unpack(repo) is None  # git never had it: nothing to do, exit 0
    for piece in (1, 2):
        _archive(repo, piece)
        _git(repo, "add", "experiments/runs/r.tgz")
        _git(repo, "commit", "-qm", f"piece {piece}")
    (repo / "experiments" / "runs" / "r.tgz").unlink()  # gone from the working tree, still in HEAD
    assert _unpack(repo) == 2
    _git(repo, "rm", "-q", "--cached", "experiments/runs/r.tgz")
    _git(repo, "commit", "-qm", "out of the tree")
    assert _unpack(repo) == 2
    assert _unpack(repo, cwd="experiments") == 2
