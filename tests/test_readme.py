"""The README's claims that code can check: its Python example runs, and what it says it returns is there."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
SHARED = ROOT.parent / "shared" / "meshes"
if not SHARED.is_dir():
    SHARED = Path("/work/shared/meshes")


def section(title: str) -> str:
    start = README.index(f"\n## {title}\n")
    end = README.find("\n## ", start + 1)
    return README[start:end if end > 0 else None]


def test_first_shell_block_holds_the_two_commands():
    block = re.search(r"```sh\n(.*?)```", README, re.S).group(1)
    lines = [line for line in block.splitlines() if line.strip()]
    assert lines == ['pip install . && surfcli plot "sin(x)*cos(y)" --shade gouraud -o surface.png',
                     'pip install ".[test]" && pytest -q']
    ci = (ROOT / ".ci" / "run").read_text()
    assert 'pip install ".[test]" && pytest -q' in ci


def test_python_api_example_runs_and_its_comments_hold(tmp_path, monkeypatch):
    code = re.search(r"```python\n(.*?)```", section("Python API"), re.S).group(1)
    shutil.copy(SHARED / "bunny.ply", tmp_path / "bunny.ply")
    shutil.copy(SHARED / "fandisk.obj", tmp_path / "fandisk.obj")
    shutil.copy(SHARED / "torus.STL", tmp_path / "part.stl")
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    frame = scope["frame"]
    assert frame.color.shape == (600, 800, 3) and frame.depth.shape == (600, 800)
    keys = re.search(r'frame\.timings\s+# \{(.*?)\}', code).group(1)
    listed = re.findall(r'"(\w+)"', keys)
    assert listed and set(listed) <= set(frame.timings), (listed, frame.timings)
    assert scope["big"].color.shape == (1200, 1600, 3)
    for name in ("surface.png", "s.png", "s.npy", "s.ply", "s.json"):
        assert (tmp_path / name).stat().st_size > 0


def test_timings_the_readme_lists_are_the_ones_printed(tmp_path):
    """--timings: every stage a run prints is in the README's list, and every listed stage (but the
    JIT's two, which depend on the cache) is printed by some run."""
    from click.testing import CliRunner
    from surfcli.cli import cli
    row = next(line for line in README.splitlines() if line.startswith("| `--timings`"))
    listed = {name for name in re.findall(r"`([a-z-]+)`", row.split("|")[2]) if not name.startswith("--")}
    printed = set()
    for args in (["plot", "x", "--depth-out", tmp_path / "d.npy"], ["render", SHARED / "torus.STL", "--shadows"]):
        res = CliRunner().invoke(cli, [str(a) for a in args] + ["--size", "40x30", "--timings", "-o",
                                                                 str(tmp_path / "o.png")])
        assert res.exit_code == 0, res.output
        printed |= {line.split(":")[0] for line in res.stderr.splitlines()}
    assert printed <= listed, printed - listed
    assert listed - printed <= {"compile", "jit-load"}, listed - printed
