"""surfcli batch and surfcli.batch(): inputs, names, failures, resume, manifest, contact sheet, dead workers."""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import signal
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import surfcli
from surfcli import batch as batch_module
from surfcli.cli import cli

MESHES = Path(__file__).resolve().parents[2] / "shared" / "meshes"
if not MESHES.is_dir():                      # a clone elsewhere (CI's): the shared folder of this machine
    MESHES = Path("/work/shared/meshes")
SMALL = ("-j", "1", "--size", "64x48", "--aa", "1")
pytestmark = pytest.mark.skipif(not MESHES.is_dir(), reason="the shared meshes are missing")


@pytest.fixture
def inputs(tmp_path) -> Path:
    """in/ with suzanne.ply, torus.STL and fandisk.obj; in/sub/ with a subdivided suzanne."""
    d = tmp_path / "in"
    (d / "sub").mkdir(parents=True)
    for name in ("suzanne.ply", "torus.STL", "fandisk.obj"):
        shutil.copy(MESHES / name, d / name)
    import trimesh
    m = trimesh.load(MESHES / "suzanne.ply", force="mesh").subdivide()
    m.export(d / "sub" / "fine.ply")
    return d


def run(*args, jobs="1"):
    res = CliRunner().invoke(cli, ["batch", *args, "-j", jobs, "--size", "64x48", "--aa", "1"])
    assert "Traceback" not in res.output, res.output
    return res


def pngs(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob("*") if p.suffix in (".png", ".jpg"))


def test_folder_recursive_glob_and_files(inputs, tmp_path):
    res = run(str(inputs), "-o", str(tmp_path / "a"))
    assert res.exit_code == 0, res.output
    assert pngs(tmp_path / "a") == ["fandisk.png", "suzanne.png", "torus.png"]
    assert "rendered 3, skipped 0, failed 0" in res.output
    res = run(str(inputs), "--recursive", "-o", str(tmp_path / "b"), jobs="2")
    assert res.exit_code == 0, res.output
    assert pngs(tmp_path / "b") == ["fandisk.png", "fine.png", "suzanne.png", "torus.png"]
    res = run(str(inputs / "*.ply"), str(inputs / "torus.STL"), "-o", str(tmp_path / "c"))
    assert res.exit_code == 0, res.output
    assert pngs(tmp_path / "c") == ["suzanne.png", "torus.png"]
    res = run(str(inputs / "**" / "*.ply"), "-r", "-o", str(tmp_path / "d"))
    assert pngs(tmp_path / "d") == ["fine.png", "suzanne.png"]
    import imageio.v3 as iio
    assert iio.imread(tmp_path / "d" / "fine.png").shape == (48, 64, 3)


def test_name_template(inputs, tmp_path):
    res = run(str(inputs / "torus.STL"), str(inputs / "suzanne.ply"), "-o", str(tmp_path / "o"),
              "--name", "{index:04d}-{parent}-{stem}-{ext}.jpg")
    assert res.exit_code == 0, res.output
    assert pngs(tmp_path / "o") == ["0001-in-torus-STL.jpg", "0002-in-suzanne-ply.jpg"]
    res = run(str(inputs / "torus.STL"), "-o", str(tmp_path / "p"), "--name", "{stem}/{name}.png")
    assert res.exit_code == 0 and (tmp_path / "p" / "torus" / "torus.STL.png").is_file()
    for bad, says in (("{nope}.png", "unknown field {nope}"), ("{stem}.txt", "unsupported image type"),
                      ("../{stem}.png", "inside the output folder"), ("{index:q}.png", "--name")):
        res = run(str(inputs / "torus.STL"), "-o", str(tmp_path / "q"), "--name", bad)
        assert res.exit_code == 2 and says in res.output, res.output


def test_collision_is_a_usage_error_before_rendering(inputs, tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    shutil.copy(MESHES / "torus.STL", other / "suzanne.stl")
    res = run(str(inputs / "suzanne.ply"), str(other / "suzanne.stl"), "-o", str(tmp_path / "o"))
    assert res.exit_code == 2
    assert "suzanne.ply" in res.output and "suzanne.stl" in res.output and "would both write" in res.output
    assert len(res.output.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
    res = run(str(inputs / "suzanne.ply"), str(other / "suzanne.stl"), "-o", str(tmp_path / "o"),
              "--name", "{name}.png")
    assert res.exit_code == 0 and pngs(tmp_path / "o") == ["suzanne.ply.png", "suzanne.stl.png"]


def broken_inputs(inputs: Path) -> list[str]:
    (inputs / "broken.ply").write_bytes(b"ply\nformat nonsense\n")
    (inputs / "empty.stl").write_bytes(b"")
    (inputs / "folder.obj").mkdir()
    (inputs / "dangling.off").symlink_to(inputs / "missing.off")
    return [str(inputs / n) for n in ("suzanne.ply", "broken.ply", "empty.stl", "folder.obj", "dangling.off",
                                      "torus.STL")]


def test_failures_are_reported_and_the_batch_goes_on(inputs, tmp_path):
    files = broken_inputs(inputs)
    out = tmp_path / "o"
    res = run(*files, "-o", str(out), "--manifest", str(out / "m.json"), jobs="2")
    assert res.exit_code == 1, res.output
    lines = res.output.strip().splitlines()
    for name in ("broken.ply", "empty.stl", "folder.obj", "dangling.off"):
        assert any(line.startswith(str(inputs / name) + ": ") for line in lines), res.output
    assert lines[-1].startswith("rendered 2, skipped 0, failed 4")
    assert pngs(out) == ["suzanne.png", "torus.png"]
    rows = json.loads((out / "m.json").read_text())
    assert [r["status"] for r in rows] == ["rendered", "failed", "failed", "failed", "failed", "rendered"]
    assert "directory" in rows[3]["error"].lower() and "empty" in rows[2]["error"]
    if os.geteuid() != 0:               # root reads anything
        secret = inputs / "secret.ply"
        shutil.copy(MESHES / "suzanne.ply", secret)
        secret.chmod(0)
        rows = surfcli.batch([secret], tmp_path / "s", size=(64, 48), aa=1, jobs=1)
        assert rows[0]["status"] == "failed" and "ermission" in rows[0]["error"]


def test_fail_fast(inputs, tmp_path):
    (inputs / "broken.ply").write_bytes(b"ply\nformat nonsense\n")
    files = [str(inputs / "broken.ply")] + [str(inputs / n) for n in ("suzanne.ply", "torus.STL", "fandisk.obj",
                                                                       "sub/fine.ply")]
    res = run(*files, "-o", str(tmp_path / "o"), "--fail-fast", "--manifest", str(tmp_path / "m.csv"))
    assert res.exit_code == 1
    rows = list(csv.DictReader(open(tmp_path / "m.csv")))
    assert rows[0]["status"] == "failed"
    assert rows[-1]["status"] == "skipped" and rows[-1]["error"] == batch_module.STOPPED
    assert "--fail-fast" in res.output.strip().splitlines()[-1]


def test_resume_skips_until_input_or_options_change(inputs, tmp_path):
    out = tmp_path / "o"
    res = run(str(inputs), "-o", str(out))
    assert "rendered 3, skipped 0" in res.output
    assert (out / ".torus.png.surfcli.json").is_file()
    stamp = (out / "torus.png").stat().st_mtime_ns
    res = run(str(inputs), "-o", str(out))
    assert res.exit_code == 0 and "rendered 0, skipped 3, failed 0" in res.output
    assert (out / "torus.png").stat().st_mtime_ns == stamp
    res = run(str(inputs), "-o", str(out), "--shade", "flat")
    assert "rendered 3, skipped 0" in res.output
    with open(inputs / "fandisk.obj", "a") as f:
        f.write("\n# changed\n")
    res = run(str(inputs), "-o", str(out), "--shade", "flat")
    assert "rendered 1, skipped 2" in res.output
    res = run(str(inputs), "-o", str(out), "--shade", "flat", "--force")
    assert "rendered 3, skipped 0" in res.output
    (out / "torus.png").unlink()                  # a deleted output is made again
    res = run(str(inputs), "-o", str(out), "--shade", "flat", "--threads", "2")     # threads: same picture
    assert "rendered 1, skipped 2" in res.output


def test_manifest_rows_in_input_order(inputs, tmp_path):
    files = [str(inputs / n) for n in ("torus.STL", "sub/fine.ply", "suzanne.ply")]
    res = run(*files, "-o", str(tmp_path / "o"), "--manifest", str(tmp_path / "m.csv"), jobs="2")
    assert res.exit_code == 0
    rows = list(csv.DictReader(open(tmp_path / "m.csv")))
    assert list(rows[0]) == ["input", "output", "status", "error", "triangles", "seconds"]
    assert [r["input"] for r in rows] == files
    assert [int(r["triangles"]) for r in rows] == [8700, 3872, 968]
    assert all(r["status"] == "rendered" and float(r["seconds"]) > 0 for r in rows)
    res = run(*files, "-o", str(tmp_path / "o"), "--manifest", str(tmp_path / "m.json"))
    rows = json.loads((tmp_path / "m.json").read_text())
    assert [r["input"] for r in rows] == files and {r["status"] for r in rows} == {"skipped"}
    assert rows[1]["triangles"] == 3872 and rows[0]["output"] == str(tmp_path / "o" / "torus.png")
    res = run(*files, "-o", str(tmp_path / "o"), "--manifest", str(tmp_path / "m.txt"))
    assert res.exit_code == 2 and "--manifest" in res.output


def test_contact_sheet(inputs, tmp_path):
    import imageio.v3 as iio
    files = broken_inputs(inputs)[:3]               # suzanne, broken, empty
    sheet = tmp_path / "sheet.png"
    res = run(*files, "-o", str(tmp_path / "o"), "--contact-sheet", str(sheet))
    assert res.exit_code == 1
    img = iio.imread(sheet)
    tw, th = batch_module.TILE
    p, lab = batch_module.PAD, batch_module.LABEL
    assert img.shape == (2 * (th + lab + p) + p, 2 * (tw + p) + p, 3)       # 3 tiles: 2 x 2
    first = img[p:p + th, p:p + tw].astype(int)
    assert (first != 255).any()                                            # the thumbnail
    failed = img[p:p + th, 2 * p + tw:2 * p + 2 * tw].astype(int)
    red = (failed[..., 0] > 180) & (failed[..., 1] < 80) & (failed[..., 2] < 80)
    assert red.sum() > 200                                                 # the red cross
    assert not ((first[..., 0] > 180) & (first[..., 1] < 80) & (first[..., 2] < 80)).any()


def test_a_killed_worker_fails_its_file_only(inputs, tmp_path, monkeypatch):
    shutil.copy(inputs / "suzanne.ply", inputs / "crash.ply")

    def hook(path):
        if Path(path).name == "crash.ply":
            os.kill(os.getpid(), signal.SIGKILL)
    monkeypatch.setattr(batch_module, "_HOOK", hook)       # the workers are forked: they have it
    files = [inputs / n for n in ("suzanne.ply", "crash.ply", "torus.STL", "fandisk.obj")]
    rows = surfcli.batch(files, tmp_path / "o", jobs=2, size=(64, 48), aa=1)
    assert [r["status"] for r in rows] == ["rendered", "failed", "rendered", "rendered"]
    assert "worker process died" in rows[1]["error"] and "SIGKILL" in rows[1]["error"]
    assert pngs(tmp_path / "o") == ["fandisk.png", "suzanne.png", "torus.png"]
    assert not [p for p in os.listdir(tmp_path / "o") if p.startswith(".crash")]


def test_bad_inputs(inputs, tmp_path):
    (tmp_path / "empty").mkdir()
    for args, says in (([str(tmp_path / "empty")], "no mesh files"),
                       ([str(inputs / "*.gltf")], "no file matches"),
                       ([str(tmp_path / "nothing.ply")], "no such file or folder")):
        res = run(*args, "-o", str(tmp_path / "o"))
        assert res.exit_code == 2 and says in res.output, res.output
        assert len(res.output.strip().splitlines()) == 1
    (tmp_path / "file").write_text("x")
    res = run(str(inputs), "-o", str(tmp_path / "file" / "out"))
    assert res.exit_code == 2 and "cannot create the output folder" in res.output
    res = run(str(inputs), "-o", str(tmp_path / "file"))
    assert res.exit_code == 2 and "is a file" in res.output
    res = run(str(inputs), "-o", str(tmp_path / "o"), "--colorbar")
    assert res.exit_code == 2


def test_symlink_loop_is_not_followed_forever(inputs, tmp_path):
    (inputs / "sub" / "loop").symlink_to(inputs, target_is_directory=True)
    files = batch_module.collect([inputs], recursive=True)
    assert sorted(p.name for p in files) == ["fandisk.obj", "fine.ply", "suzanne.ply", "torus.STL"]
    res = run(str(inputs), "-r", "-o", str(tmp_path / "o"))
    assert res.exit_code == 0 and "rendered 4" in res.output
    (inputs / "sub" / "again").symlink_to(inputs, target_is_directory=True)      # two loops: 2^depth paths
    files = batch_module.collect([str(inputs / "**" / "*.ply")], recursive=True)
    assert files == [inputs / "suzanne.ply", inputs / "sub" / "fine.ply"]        # each by its shortest path


def test_python_api(inputs, tmp_path):
    assert callable(surfcli.batch) and surfcli.batch is batch_module
    rows = surfcli.batch(str(inputs), tmp_path / "o", name="{stem}.png", jobs=1, size="64x48", aa=1,
                         shade="flat", manifest=tmp_path / "m.json")
    assert [r["status"] for r in rows] == ["rendered"] * 3
    assert json.loads((tmp_path / "m.json").read_text()) == rows
    with pytest.raises(batch_module.BatchError, match="no such file"):
        surfcli.batch(tmp_path / "missing.ply", tmp_path / "o")
    with pytest.raises(ValueError, match="shade"):
        surfcli.batch(str(inputs), tmp_path / "o", shade="bogus")


def test_progress_bar_draws_on_a_terminal_only():
    buf = io.StringIO()
    bar = batch_module.Progress(2, buf, bar=True)
    bar.step({"input": "a.ply", "status": "rendered", "error": ""})
    bar.step({"input": "b.ply", "status": "failed", "error": "empty file"})
    bar.close()
    text = buf.getvalue()
    assert "2/2" in text and "1 failed" in text and "files/s" in text and "b.ply: empty file\n" in text
    buf = io.StringIO()
    quiet = batch_module.Progress(1, buf, bar=False)
    quiet.step({"input": "a.ply", "status": "rendered", "error": ""})
    assert buf.getvalue() == ""


def test_ctrl_c_lets_the_renders_under_way_finish_and_the_next_run_resumes(inputs, tmp_path, monkeypatch):
    def hook(path):
        if Path(path).name == "torus.STL":
            os.kill(os.getppid(), signal.SIGINT)        # Ctrl-C reaches the parent while this file renders
    monkeypatch.setattr(batch_module, "_HOOK", hook)
    files = [inputs / n for n in ("suzanne.ply", "torus.STL", "fandisk.obj", "sub/fine.ply")] + \
        [shutil.copy(inputs / "suzanne.ply", inputs / f"copy{i}.ply") for i in range(4)]
    manifest = tmp_path / "m.json"
    with pytest.raises(KeyboardInterrupt):
        surfcli.batch(files, tmp_path / "o", jobs=1, size=(64, 48), aa=1, manifest=manifest)
    rows = json.loads(manifest.read_text())
    assert [r["status"] for r in rows[:2]] == ["rendered", "rendered"]
    assert rows[-1]["error"] == batch_module.INTERRUPTED
    left = [p for p in os.listdir(tmp_path / "o") if not p.endswith((".png", ".surfcli.json"))]
    assert left == []
    monkeypatch.setattr(batch_module, "_HOOK", None)
    rows = surfcli.batch(files, tmp_path / "o", jobs=1, size=(64, 48), aa=1)
    assert [r["status"] for r in rows[:2]] == ["skipped", "skipped"] and rows[-1]["status"] == "rendered"


def test_a_file_over_the_budget_fails_alone(inputs, tmp_path):
    import trimesh
    big = trimesh.load(inputs / "sub" / "fine.ply", force="mesh").subdivide().subdivide()
    big.export(inputs / "big.ply")
    res = run(str(inputs / "big.ply"), str(inputs / "suzanne.ply"), "-o", str(tmp_path / "o"), "--max-memory", "2M")
    assert res.exit_code == 1
    assert f"{inputs / 'big.ply'}: this render needs about" in res.output and "over the budget" in res.output
    assert pngs(tmp_path / "o") == ["suzanne.png"]


def test_a_files_warnings_reach_the_parent(tmp_path):
    """A warning raised while a worker renders a file (here: its MTL names a missing texture) is printed
    by the batch as 'path: warning: ...', and the file still renders."""
    import shutil
    from click.testing import CliRunner
    from surfcli.cli import cli
    src = tmp_path / "in"
    src.mkdir()
    for name in ("capsule.obj", "capsule.mtl"):
        shutil.copy(MESHES / name, src / name)
    r = CliRunner().invoke(cli, ["batch", str(src), "-o", str(tmp_path / "out"), "--size", "64x48", "--aa", "1",
                                 "--jobs", "1"])
    assert r.exit_code == 0, r.output
    assert f"{src / 'capsule.obj'}: warning: texture capsule0.jpg is missing" in r.output
    assert (tmp_path / "out" / "capsule.png").exists()


def test_batch_turntable_writes_one_animation_per_file(tmp_path):
    """--turntable with batch: one animation per file (default name {stem}.gif), resumed like images
    (a different frame count renders again), a frame template refused, --fps alone refused."""
    import shutil
    from click.testing import CliRunner
    from PIL import Image
    from surfcli.cli import cli
    src = tmp_path / "in"
    src.mkdir()
    for name in ("suzanne.ply", "torus.STL"):
        shutil.copy(MESHES / name, src / name)
    out = tmp_path / "out"
    base = ["batch", str(src), "-o", str(out), "--size", "64x48", "--aa", "1", "--jobs", "1"]
    r = CliRunner().invoke(cli, base + ["--turntable", "5", "--manifest", str(tmp_path / "m.json")])
    assert r.exit_code == 0, r.output
    for stem in ("suzanne", "torus"):
        with Image.open(out / f"{stem}.gif") as im:
            assert im.n_frames == 5 and im.info.get("loop") == 0
    rows = json.loads((tmp_path / "m.json").read_text())
    assert [row["status"] for row in rows] == ["rendered", "rendered"] and all(row["triangles"] for row in rows)
    r = CliRunner().invoke(cli, base + ["--turntable", "5"])
    assert r.exit_code == 0 and "skipped 2" in r.output, r.output
    r = CliRunner().invoke(cli, base + ["--turntable", "3"])
    assert r.exit_code == 0 and "rendered 2" in r.output, r.output
    with Image.open(out / "torus.gif") as im:
        assert im.n_frames == 3
    r = CliRunner().invoke(cli, base + ["--turntable", "3", "--name", "{stem}-{index:04d}.png"])
    assert r.exit_code == 2 and "animation" in r.output
    r = CliRunner().invoke(cli, base + ["--fps", "10"])
    assert r.exit_code == 2 and "--turntable" in r.output
