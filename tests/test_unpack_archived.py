"""experiments/unpack_archived.sh: which version of a run archive it restores from a git repository, and a run
carried in parts (experiments/parts.sh) joined only when the parts make the file they were cut from."""

import pathlib
import subprocess
import tarfile

import numpy as np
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


PARTS = SCRIPT.parent / "parts.sh"


def _uploaded(tmp_path, mib_parts, into="runs/upload"):
    """r.tgz (a run folder r/ with ~2.5 MiB of random bytes) split by parts.sh into `into` at 1 MiB a part."""
    (tmp_path / "src" / "r").mkdir(parents=True)
    payload = np.random.default_rng(0).bytes(int(2.5 * 2**20))  # incompressible, so the archive has 3 parts
    (tmp_path / "src" / "r" / "state.bin").write_bytes(payload)
    archive = tmp_path / "r.tgz"
    with tarfile.open(archive, "w:gz") as tar:
        tar.add(tmp_path / "src" / "r", arcname="r")
    subprocess.run(["bash", str(PARTS), "split", str(archive), str(tmp_path / into), str(mib_parts)],
                   check=True, capture_output=True)
    return payload


def _unpack_uploaded(tmp_path):
    return subprocess.run(["bash", "-c", f'source "{SCRIPT}"; unpack_uploaded runs/upload/r.tgz runs/fig'],
                          cwd=tmp_path, capture_output=True, text=True)


def test_parts_join_into_the_run_they_were_cut_from(tmp_path):
    payload = _uploaded(tmp_path, 1)
    parts = sorted((tmp_path / "runs" / "upload").glob("r.tgz.part_*"))
    assert [p.name for p in parts] == ["r.tgz.part_00", "r.tgz.part_01", "r.tgz.part_02"]
    assert all(p.stat().st_size == 2**20 for p in parts[:2])
    out = _unpack_uploaded(tmp_path)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "runs" / "fig" / "r" / "state.bin").read_bytes() == payload


@pytest.mark.parametrize("damage", ["drop", "cut"])
def test_parts_that_do_not_make_the_file_start_nothing(tmp_path, damage):
    _uploaded(tmp_path, 1)
    last = tmp_path / "runs" / "upload" / "r.tgz.part_02"
    if damage == "drop":
        last.unlink()
    else:
        last.write_bytes(last.read_bytes()[:-1])
    out = _unpack_uploaded(tmp_path)
    assert out.returncode == 1
    assert "sha256" in out.stderr
    assert not (tmp_path / "runs" / "fig" / "r").exists()
    assert not (tmp_path / "runs" / "upload" / "r.tgz").exists()  # no half-joined file left to be mistaken


def test_no_parts_is_nothing_to_do(tmp_path):
    out = _unpack_uploaded(tmp_path)
    assert out.returncode == 0 and not (tmp_path / "runs" / "fig").exists()


def test_parts_kept_in_git_history_come_back_and_join(repo):
    """Parts committed and then removed from the tree (so that a call does not send them) are fetched back."""
    payload = _uploaded(repo, 1, into="experiments/runs/upload")
    _git(repo, "add", "experiments/runs/upload")
    _git(repo, "commit", "-qm", "parts")
    _git(repo, "rm", "-rq", "experiments/runs/upload")
    _git(repo, "commit", "-qm", "parts out of the tree")
    assert not (repo / "experiments" / "runs" / "upload").exists()
    fetch = subprocess.run(["bash", str(PARTS), "fetch", "experiments/runs/upload/r.tgz", "runs/upload"],
                           cwd=repo, capture_output=True, text=True)
    assert fetch.returncode == 0, fetch.stderr
    assert sorted(p.name for p in (repo / "runs" / "upload").iterdir()) == [
        "r.tgz.part_00", "r.tgz.part_01", "r.tgz.part_02", "r.tgz.sha256"]
    out = _unpack_uploaded(repo)
    assert out.returncode == 0, out.stderr
    assert (repo / "runs" / "fig" / "r" / "state.bin").read_bytes() == payload


def test_fetching_parts_never_committed_fails(repo):
    out = subprocess.run(["bash", str(PARTS), "fetch", "experiments/runs/upload/r.tgz", "runs/upload"],
                         cwd=repo, capture_output=True, text=True)
    assert out.returncode == 1 and "never committed" in out.stderr
    assert not list((repo / "runs" / "upload").glob("r.tgz*"))
