"""The one kernel policy: the Numba cache folder and its writable fallback."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import surfcli
import surfcli.kernels as kernels


def test_package_folder_used_when_writable(monkeypatch, tmp_path):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    kernels._cache_dir_fallback()
    assert "NUMBA_CACHE_DIR" not in os.environ            # Numba's own __pycache__ next to the source


def test_user_cache_when_the_package_folder_is_read_only(monkeypatch, tmp_path):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    here = os.path.dirname(os.path.abspath(kernels.__file__))
    real = kernels._writable
    monkeypatch.setattr(kernels, "_writable", lambda path: False if path.startswith(here) else real(path))
    kernels._cache_dir_fallback()
    assert os.environ["NUMBA_CACHE_DIR"] == str(tmp_path / "surfcli" / "numba")
    assert (tmp_path / "surfcli" / "numba").is_dir()


def test_temp_folder_when_nothing_else_is_writable(monkeypatch, tmp_path):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(kernels.tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    real = kernels._writable
    allowed = str(tmp_path / "tmp")
    monkeypatch.setattr(kernels, "_writable", lambda path: path.startswith(allowed) and real(path))
    kernels._cache_dir_fallback()
    assert os.environ["NUMBA_CACHE_DIR"].startswith(allowed)


def test_an_explicit_cache_folder_is_kept(monkeypatch, tmp_path):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    monkeypatch.setattr(kernels, "_writable", lambda path: False)
    kernels._cache_dir_fallback()
    assert os.environ["NUMBA_CACHE_DIR"] == str(tmp_path / "mine")


def test_jit_kernels_compile_into_the_fallback_folder(tmp_path):
    """A JIT run with the fallback folder really caches there (fresh process)."""
    # one small kernel, compiled and cached (a whole render would compile every kernel: minutes)
    code = textwrap.dedent("""
        import surfcli.kernels as k
        k._writable = lambda path, real=k._writable: False if path.startswith(k.__path__[0]) else real(path)
        import numpy as np
        from surfcli.kernels import geometry
        used = np.zeros(3, dtype=np.uint8)
        geometry._used_mask(np.array([[0, 1, 2]], dtype=np.int32), used)
        assert used.tolist() == [1, 1, 1]
    """)
    env = dict(os.environ, SURFCLI_JIT="1", XDG_CACHE_HOME=str(tmp_path))
    env.pop("NUMBA_CACHE_DIR", None)
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    cached = list((tmp_path / "surfcli" / "numba").rglob("*.nbi"))
    assert cached, "no Numba index file in the fallback cache folder"
    assert surfcli.__version__


def test_stale_cache_is_dropped_when_a_kernel_source_changes(monkeypatch, tmp_path):
    """Numba checks a cached kernel against its own file only; the package drops its whole
    cache when the hash of the kernel sources differs from the one stored beside it."""
    cache = tmp_path / "cache"
    folder = cache / "kernels_abc"                      # Numba's <source folder>_<hash> layout
    folder.mkdir(parents=True)
    for name in ("fill._draw_tiles-1.py311.nbi", "shade._base_pass-2.py311.1.nbc", "other.f-1.py311.nbi"):
        (folder / name).write_text("x")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache))
    (cache / kernels.STAMP).write_text("12345")         # another version's sources
    kernels._drop_stale_cache.__wrapped__()
    assert sorted(p.name for p in folder.iterdir()) == ["other.f-1.py311.nbi"]
    from surfcli.kernels.aot import source_hash
    assert (cache / kernels.STAMP).read_text() == str(source_hash())
    (folder / "fill._draw_tiles-1.py311.nbi").write_text("x")
    kernels._drop_stale_cache.__wrapped__()             # same sources: kept
    assert (folder / "fill._draw_tiles-1.py311.nbi").exists()
