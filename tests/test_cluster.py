"""surfcli batch --scheduler: the same batch on a Dask distributed cluster (a LocalCluster of 2 processes)."""

from __future__ import annotations

import csv
import json
import os
import shutil
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

distributed = pytest.importorskip("distributed")

import surfcli  # noqa: E402
from surfcli import cluster  # noqa: E402
from surfcli.cli import cli  # noqa: E402

MESHES = Path(__file__).resolve().parents[2] / "shared" / "meshes"
if not MESHES.is_dir():
    MESHES = Path("/work/shared/meshes")
pytestmark = pytest.mark.skipif(not MESHES.is_dir(), reason="the shared meshes are missing")
SMALL = dict(size=(64, 48), aa=1)
SMALL_CLI = ["--size", "64x48", "--aa", "1"]


@pytest.fixture(scope="module")
def scheduler():
    """The address of a LocalCluster of 2 worker processes (1 thread each) that import this checkout."""
    root = str(Path(surfcli.__file__).resolve().parents[1])
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = root + (os.pathsep + old if old else "")
    import dask
    try:
        # a death is KilledWorker at once; one task at a time per worker (saturation 1.0: the scheduler
        # keeps the rest queued), so only the task that kills its worker is on it when it dies
        with dask.config.set({"distributed.scheduler.allowed-failures": 0,
                              "distributed.scheduler.worker-saturation": 1.0}):
            c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                         silence_logs=40)
    finally:
        if old is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = old
    try:
        yield c.scheduler_address
    finally:
        c.close()


@pytest.fixture
def inputs(tmp_path) -> Path:
    """suzanne.ply, torus.STL, Duck.glb, and capsule.obj with its MTL and texture."""
    d = tmp_path / "in"
    d.mkdir()
    for name in ("suzanne.ply", "torus.STL", "Duck.glb", "capsule.obj", "capsule.mtl", "capsule0.jpg"):
        shutil.copy(MESHES / name, d / name)
    return d


def files_of(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file() and p.suffix != ".csv"}


def test_companions_are_what_the_input_names(inputs):
    assert cluster.companions(inputs / "capsule.obj") == ["capsule.mtl", "capsule0.jpg"]
    assert cluster.companions(inputs / "Duck.glb") == []
    payload = cluster.payload(inputs / "capsule.obj")
    assert sorted(payload) == ["capsule.mtl", "capsule.obj", "capsule0.jpg"]
    (inputs / "scene.gltf").write_text(json.dumps({"buffers": [{"uri": "scene%20data.bin"}, {"uri": "data:,x"}],
                                                   "images": [{"uri": "tex/a.png"}, {"uri": "../x.png"}]}))
    (inputs / "scene data.bin").write_bytes(b"\0")
    (inputs / "tex").mkdir()
    (inputs / "tex" / "a.png").write_bytes(b"\0")
    assert cluster.companions(inputs / "scene.gltf") == ["scene data.bin", "tex/a.png"]


def test_same_outputs_as_the_local_batch_and_resume(scheduler, inputs, tmp_path):
    local, remote = tmp_path / "local", tmp_path / "remote"
    rows_local = surfcli.batch(inputs, local, jobs=1, manifest=local / "m.csv", **SMALL)
    rows = surfcli.batch(inputs, remote, scheduler=scheduler, manifest=remote / "m.csv", **SMALL)
    assert [r["status"] for r in rows] == ["rendered"] * 4
    assert files_of(remote) == files_of(local)           # images and sidecars, bit for bit
    assert [(r["input"], r["status"], r["triangles"]) for r in rows] == \
        [(str(Path(r["input"])), r["status"], r["triangles"]) for r in rows_local]
    assert sorted(os.listdir(remote)) == sorted(os.listdir(local))   # no temporary files left
    with open(remote / "m.csv", newline="") as f:
        manifest = list(csv.DictReader(f))
    assert [m["status"] for m in manifest] == ["rendered"] * 4
    assert manifest[0]["output"] == str(remote / "Duck.png")
    # resume: nothing goes to the cluster again; a changed input is rendered again
    again = surfcli.batch(inputs, remote, scheduler=scheduler, **SMALL)
    assert [r["status"] for r in again] == ["skipped"] * 4
    assert again[0]["triangles"] == rows[0]["triangles"]
    shutil.copy(MESHES / "suzanne.ply", inputs / "torus.STL")
    third = surfcli.batch(inputs, remote, scheduler=scheduler, **SMALL)
    assert [r["status"] for r in third] == ["skipped", "skipped", "skipped", "rendered"]


def test_failures_are_rows_and_the_cli(scheduler, inputs, tmp_path):
    os.remove(inputs / "capsule0.jpg")                   # a warning, still rendered
    (inputs / "broken.ply").write_bytes(b"ply\nthis is not a mesh\n")
    (inputs / "folder.obj").mkdir()
    out = tmp_path / "o"
    res = CliRunner().invoke(cli, ["batch", str(inputs), "-o", str(out), "--scheduler", scheduler,
                                   "--manifest", str(out / "m.json"), *SMALL_CLI])
    assert "Traceback" not in res.output, res.output
    assert res.exit_code == 1, res.output
    lines = res.output.strip().splitlines()
    assert lines[-1].startswith("rendered 4, skipped 0, failed 2"), res.output
    assert f"{inputs / 'capsule.obj'}: warning: texture capsule0.jpg is missing" in res.output
    assert any(line.startswith(f"{inputs / 'broken.ply'}: ") for line in lines), res.output
    rows = {Path(r["input"]).name: r for r in json.loads((out / "m.json").read_text())}
    assert "directory" in rows["folder.obj"]["error"].lower()
    assert "surfcli-dask-" not in rows["broken.ply"]["error"]
    local = surfcli.batch([inputs / "broken.ply", inputs / "folder.obj"], tmp_path / "l", jobs=1, **SMALL)
    assert [r["error"] for r in local] == [rows["broken.ply"]["error"], rows["folder.obj"]["error"]]
    # --fail-fast: the batch stops after the first failure
    res = CliRunner().invoke(cli, ["batch", str(inputs / "broken.ply"), str(inputs / "suzanne.ply"),
                                   "-o", str(tmp_path / "ff"), "--scheduler", scheduler, "--fail-fast", *SMALL_CLI])
    assert res.exit_code == 1 and "--fail-fast" in res.output.strip().splitlines()[-1], res.output


def test_an_unreachable_scheduler_is_one_line(inputs, tmp_path):
    t = time.perf_counter()
    res = CliRunner().invoke(cli, ["batch", str(inputs / "suzanne.ply"), "-o", str(tmp_path / "o"),
                                   "--scheduler", "tcp://127.0.0.1:1", *SMALL_CLI])
    assert time.perf_counter() - t < 15
    assert res.exit_code == 1, res.output
    assert res.output.strip().splitlines() == [res.output.strip()], res.output
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:1" in res.output
    with pytest.raises(cluster.ClusterError, match="cannot reach"):
        surfcli.batch(inputs / "suzanne.ply", tmp_path / "p", scheduler="tcp://127.0.0.1:1", **SMALL)


def test_in_flight_bound(scheduler):
    with distributed.Client(scheduler, timeout="3s", set_as_default=False) as client:
        assert cluster.in_flight(client) == 4


class CrashOn(distributed.WorkerPlugin):
    """On every worker (also those started again): rendering a file named crash.ply kills the process."""

    def setup(self, worker):
        from surfcli import batch

        def hook(path):
            if Path(path).name == "crash.ply":
                os._exit(3)
        batch._HOOK = hook


def test_a_worker_that_dies_fails_its_file_only(scheduler, inputs, tmp_path):
    import sys
    import cloudpickle
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    shutil.copy(inputs / "suzanne.ply", inputs / "crash.ply")
    with distributed.Client(scheduler, timeout="3s", set_as_default=False) as client:
        client.register_plugin(CrashOn(), name="crash-on")
        try:
            rows = surfcli.batch(inputs, tmp_path / "o", scheduler=scheduler, **SMALL)
        finally:
            client.unregister_worker_plugin("crash-on")
            client.run(lambda: setattr(__import__("surfcli.batch").batch, "_HOOK", None))
    by_name = {Path(r["input"]).name: r for r in rows}
    assert by_name["crash.ply"]["status"] == "failed"
    assert by_name["crash.ply"]["error"].startswith("the worker process died while rendering it (KilledWorker")
    # the rest goes on: the others render, except that a file assigned to the dying worker at the same
    # moment may be lost with it (KilledWorker too, with allowed-failures 0); a second run renders those
    rendered = {n for n, r in by_name.items() if r["status"] == "rendered"}
    others = {"Duck.glb", "capsule.obj", "suzanne.ply", "torus.STL"}
    assert len(rendered) >= 3 and rendered <= others
    for n in others - rendered:
        assert by_name[n]["error"].startswith("the worker process died while rendering it (KilledWorker")
    again = surfcli.batch(inputs, tmp_path / "o", scheduler=scheduler, **SMALL)
    assert {Path(r["input"]).name for r in again if r["status"] in ("rendered", "skipped")} == others | {"crash.ply"}
