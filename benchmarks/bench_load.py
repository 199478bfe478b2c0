"""Loading mesh files without normals: surfcli's crease normals against trimesh's smooth normals.

    python benchmarks/bench_load.py [--subdivide 3] [--repeats 5] [--mesh PATH]

The shared bunny, subdivided (1M triangles at 3), is written once to a
temporary folder as a binary STL (triangles share no vertices) and as a
binary PLY without normals.  Each file is then loaded, alternating sides and
flipping the order every repeat:

* ours: ``surfcli.load(path)`` -- the file's checks, trimesh's parser, bad
  faces dropped, corners welded by position and normals averaged with sharp
  edges kept (the default 60-degree crease);
* ours, no crease: ``surfcli.load(path, crease=None)`` -- the same without the
  normals (what the crease costs);
* peer: ``trimesh.load(path, process=True)`` and its ``vertex_normals`` --
  trimesh merges duplicate vertices and averages normals (no crease), the
  nearest thing a trimesh user does to get smooth normals from a file.

Prints medians and the ratio ours / peer (> 1: surfcli faster).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--subdivide", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--mesh", type=Path, default=common.DEFAULT_MESH)
    args = ap.parse_args(argv)
    surfcli, why = common.import_ours("mesh")
    if surfcli is None:
        common.skip_ours(why)
    import trimesh

    vertices, faces = common.load_mesh(args.mesh, args.subdivide)
    res = {"benchmark": "load", "triangles": len(faces), "repeats": args.repeats, "rows": {}}
    print(f"== loading {len(faces):,} triangles without normals, {args.repeats} alternating repeats ==")
    with tempfile.TemporaryDirectory(prefix="surfcli-bench-load-") as folder:
        source = trimesh.Trimesh(vertices, faces, process=False)
        files = {"STL": Path(folder) / "bunny.stl", "PLY": Path(folder) / "bunny.ply"}
        source.export(files["STL"])
        source.export(files["PLY"], vertex_normal=False)

        def peer(path):
            m = trimesh.load(path, process=True)
            return len(m.vertex_normals)

        sides = {"peer": peer}
        if surfcli is not None:
            sides["ours"] = lambda path: surfcli.load(path).n_vertices
            sides["ours, no crease"] = lambda path: surfcli.load(path, crease=None).n_vertices
        for kind, path in files.items():
            times = {name: [] for name in sides}
            counts = {}
            names = list(sides)
            for repeat in range(args.repeats + 1):               # the first round warms up (imports, caches)
                order = names if repeat % 2 == 0 else names[::-1]
                for name in order:
                    t = time.perf_counter()
                    counts[name] = sides[name](path)
                    if repeat:
                        times[name].append(time.perf_counter() - t)
            print(f"-- {kind} ({path.stat().st_size / 1e6:.0f} MB)")
            medians = {name: statistics.median(ts) for name, ts in times.items()}
            for name, m in medians.items():
                print(f"  {name:16s} {m:7.3f} s   {counts[name]:>9,} vertices with normals")
            row = {"median_s": medians, "vertices": counts}
            if "ours" in medians:
                row["speed_ratio"] = medians["peer"] / medians["ours"]
                row["crease_cost_s"] = medians["ours"] - medians["ours, no crease"]
                print(f"  ratio ours/peer speed: {common.fmt_ratio(row['speed_ratio'])} (>1 = surfcli faster); "
                      f"the crease normals cost {row['crease_cost_s']:.3f} s")
            res["rows"][kind] = row
    return res


if __name__ == "__main__":
    main()
