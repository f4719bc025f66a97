"""Issue 28, the red team's third round: each defect as it was found, and a variant of it."""

import json
import os
import socket
import stat
import subprocess

import numpy as np
import pytest

from scanmesh.cli import main
from scanmesh.io import outputs
from scanmesh.tools.samples import sample, write_cloud


@pytest.fixture
def job(tmp_path):
    """A cloud, a mesh made from it, and their bytes, to prove nothing was touched."""
    write_cloud(tmp_path / "cl.xyz", sample("first", 3000, seed=4) * [0.2, 0.2, 0.2])
    assert main(["triangulate", str(tmp_path / "cl.xyz"), "-o", str(tmp_path / "m.stl"), "--quiet"]) == 0
    return tmp_path, {p: p.read_bytes() for p in (tmp_path / "cl.xyz", tmp_path / "m.stl")}


def _untouched(files):
    return all(p.read_bytes() == b for p, b in files.items())


def _one_line(capsys, says):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and says in err, err


# 1. an output reached through another path to the input: a hard link, a bind mount
@pytest.mark.parametrize("command", ["triangulate", "check"])
def test_1_a_hard_link_to_the_input_is_refused_as_the_input(job, command, capsys):
    d, files = job
    os.link(d / "cl.xyz", d / "hard.stl")
    argv = {
        "triangulate": ["triangulate", str(d / "cl.xyz"), "-o", str(d / "hard.stl")],
        "check": ["check", str(d / "m.stl"), str(d / "cl.xyz"), "--json", str(d / "hard.stl")],
    }[command]
    assert main(argv) == 2
    _one_line(capsys, "would overwrite the input")
    assert _untouched(files)


def test_1_a_bind_mount_of_the_input_folder_is_refused(job, capsys):
    d, files = job
    (d / "b").mkdir()
    if subprocess.run(["mount", "--bind", str(d), str(d / "b")], capture_output=True).returncode != 0:
        pytest.skip("cannot bind-mount here (needs root)")
    try:
        assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "b" / "cl.xyz")]) == 2
        _one_line(capsys, "would overwrite the input")
        assert _untouched(files)
    finally:
        subprocess.run(["umount", str(d / "b")], check=True)


def test_1_two_outputs_that_are_one_file_by_a_hard_link_are_refused(job, capsys):
    d, files = job
    (d / "o.stl").write_text("old")
    os.link(d / "o.stl", d / "o.json")
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "o.stl"), "--json", str(d / "o.json")]) == 2
    _one_line(capsys, "outputs must be different files")


# 2. every output name checked before any work, and a failed rename undoes the ones before it
def test_2_an_output_name_too_long_is_refused_before_any_work(job, capsys):
    d, files = job
    (d / "o.stl").write_text("old")
    long_json = d / ("y" * 256 + ".json")
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "o.stl"), "--json", str(long_json)]) == 2
    _one_line(capsys, "long")  # "File name too long", or our own word where stat does not say it
    assert (d / "o.stl").read_text() == "old"


def test_2_a_rename_that_fails_puts_back_the_outputs_renamed_before_it(tmp_path, monkeypatch):
    a, b = tmp_path / "a.stl", tmp_path / "b.json"
    a.write_text("old a")
    b.write_text("old b")
    real_replace = os.replace

    def failing_second(src, dst):
        if os.fspath(dst) == str(b) and ".tmp" in os.fspath(src):
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_second)
    with pytest.raises(outputs.ScanmeshError, match="No space left"):
        with outputs.staged_outputs():
            outputs.atomic_write(a, lambda fh: fh.write(b"new a"))
            outputs.atomic_write(b, lambda fh: fh.write(b"new b"))
    assert a.read_text() == "old a" and b.read_text() == "old b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.stl", "b.json"]  # no temporary or backup left


# 3. a symlink loop is refused; a replaced output keeps its mode
def test_3_an_output_that_is_a_symlink_loop_is_refused(job, capsys):
    d, _ = job
    os.symlink(d / "loop.stl", d / "loop.stl")
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "loop.stl")]) == 2
    _one_line(capsys, "symlink loop")
    assert os.path.islink(d / "loop.stl")


@pytest.mark.parametrize("mode", [0o600, 0o640, 0o755])
def test_3_a_replaced_output_keeps_its_mode(job, mode):
    d, _ = job
    os.chmod(d / "m.stl", mode)
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "m.stl"), "--quiet"]) == 0
    assert stat.S_IMODE(os.stat(d / "m.stl").st_mode) == mode


# 30. a name ending in a separator names a folder
@pytest.mark.parametrize("name", ["o.stl/", "sub/"])
def test_30_an_output_ending_in_a_separator_is_refused(job, name, capsys):
    d, _ = job
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d) + "/" + name]) == 2
    _one_line(capsys, "names a folder")
    assert not (d / "o.stl").exists()


# 31. a killed run's temporary files are removed by the next run; a live run's are kept
def test_31_a_dead_runs_temporary_files_and_tile_folders_are_removed(job):
    d, _ = job
    host = socket.gethostname()
    dead = subprocess.run(["sh", "-c", "echo $$"], capture_output=True, text=True).stdout.strip()  # exited
    stale = d / f".scanmesh-{host}-{dead}-abcd1234.tmp"
    stale.write_bytes(b"x" * 1000)
    tiles = d / f"scanmesh-tiles-{host}-{dead}-k3j4"
    (tiles / "piece").mkdir(parents=True)
    live = d / f".scanmesh-{host}-{os.getpid()}-zzzz9999.tmp"  # ours, running: kept
    live.write_bytes(b"y")
    other = d / f".scanmesh-elsewhere-{dead}-abcd1234.tmp"  # another host's: not ours to judge
    other.write_bytes(b"z")
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "m.stl"), "--quiet"]) == 0
    assert not stale.exists() and not tiles.exists()
    assert live.exists() and other.exists()


def test_json_still_lands_with_the_mesh(job):
    d, _ = job
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "n.stl"), "--json", str(d / "n.json"), "--quiet"]) == 0
    assert json.loads((d / "n.json").read_text())["triangles"] > 0
    assert np.isfinite(json.loads((d / "n.json").read_text())["error"])
