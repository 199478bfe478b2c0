"""Peer drivers for the surfcli benchmarks.

Everything here measures *other* software doing the same job as surfcli, so
that each benchmark can run our side and the peer side in one run, on the
same (shared, noisy) machine, alternating, and print ratios.

* :class:`Llvmpipe` - Mesa's software OpenGL rasterizer through a headless EGL
  context (moderngl).  ``draw_mesh`` is the same work as surfcli's "raster"
  stage (transform, clip, triangle setup, z-buffered rasterization and a
  Gouraud fill of per-vertex colours); ``fill_layers`` measures raw
  depth-tested fill rate.
* :func:`run_process` / :func:`run_once` - whole-process wall time and peak RSS
  of a child (gnuplot, a ``python -c`` matplotlib script, the ``surfcli`` CLI).
* :func:`gnuplot_cmd` / :func:`matplotlib_cmd` - the same function plot as
  ``surfcli plot "sin(x)*cos(y)" --grid NxN --size 800x600``.

A peer that is not installed raises :class:`PeerMissing`; scripts catch it
and skip that peer with the message.

Conventions (shared with surfcli): matrices are row-major numpy arrays,
``view`` maps world to eye (eye looks down -Z), ``projection`` maps eye to
OpenGL clip space.  Pixel (i, j) with row 0 at the top samples NDC
x = 2(i+0.5)/W - 1, y = 1 - 2(j+0.5)/H, so every image read back from OpenGL
(row 0 at the bottom) is flipped vertically here before it is returned.
"""

from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


class PeerMissing(RuntimeError):
    """A peer program or library is not available on this machine."""


# --------------------------------------------------------------------------
# Small camera helpers (row-major, OpenGL conventions).  Used by the self-check
# and by the benchmarks when surfcli's own camera is not available.
# --------------------------------------------------------------------------

def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """(4, 4) float64 world->eye, eye at `eye` looking at `target` (-Z forward)."""
    eye = np.asarray(eye, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    up = np.asarray(up, dtype=np.float64)
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    if np.linalg.norm(s) < 1e-12:          # looking along `up`: pick another up
        s = np.cross(f, np.array([0.0, 1.0, 0.0]))
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fovy_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """(4, 4) float64 OpenGL perspective projection (NDC z = -1 at `near`)."""
    f = 1.0 / np.tan(np.radians(fovy_deg) / 2.0)
    p = np.zeros((4, 4))
    p[0, 0] = f / aspect
    p[1, 1] = f
    p[2, 2] = (far + near) / (near - far)
    p[2, 3] = 2.0 * far * near / (near - far)
    p[3, 2] = -1.0
    return p


def framing_camera(vertices: np.ndarray, width: int, height: int,
                   direction=(1.0, -1.6, 0.9), fovy_deg: float = 30.0):
    """A simple Z-up look-at + perspective that frames `vertices`.

    Only a stand-in for surfcli's own default camera (used when surfcli is not
    importable, and by the self-check).  Returns (view, projection).
    """
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    centre = (lo + hi) / 2.0
    radius = float(np.linalg.norm(hi - lo) / 2.0) or 1.0
    aspect = width / height
    half = np.radians(fovy_deg) / 2.0
    half_min = min(half, np.arctan(np.tan(half) * aspect))
    dist = radius / np.sin(half_min) * 1.02
    d = np.asarray(direction, dtype=np.float64)
    eye = centre + d / np.linalg.norm(d) * dist
    view = look_at(eye, centre)
    proj = perspective(fovy_deg, aspect, max(dist - radius * 1.5, dist * 1e-3), dist + radius * 1.5)
    return view, proj


def headlight_colors(vertices, faces, view, base=(0.85, 0.72, 0.55)) -> np.ndarray:
    """(n, 3) float32 Lambert colours lit from the camera (a Gouraud stand-in)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    acc = np.zeros_like(v)
    for k in range(3):
        np.add.at(acc, f[:, k], cross)
    n = acc / np.maximum(np.linalg.norm(acc, axis=1, keepdims=True), 1e-300)
    eye = -view[:3, :3].T @ view[:3, 3]
    to_eye = eye - v
    to_eye /= np.maximum(np.linalg.norm(to_eye, axis=1, keepdims=True), 1e-300)
    lam = np.abs(np.einsum("ij,ij->i", n, to_eye))
    return (np.asarray(base)[None, :] * (0.15 + 0.85 * lam)[:, None]).astype(np.float32)


def ndc_to_eye_depth(z_ndc, projection) -> np.ndarray:
    """Eye-space depth (-z_eye) of NDC z, for a projection whose z and w rows
    do not depend on eye x, y (perspective or orthographic)."""
    p = np.asarray(projection, dtype=np.float64)
    z = np.asarray(z_ndc, dtype=np.float64)
    z_eye = (p[2, 3] - z * p[3, 3]) / (z * p[3, 2] - p[2, 2])
    return -z_eye


def gl_mat4_bytes(m: np.ndarray) -> bytes:
    """Bytes of a row-major (4, 4) matrix for a GLSL ``mat4`` uniform.

    GLSL reads 16 floats column by column, so the row-major matrix is written
    transposed; in the shader ``M * v`` then means the same as ``m @ v`` here.
    """
    m = np.asarray(m, dtype=np.float64)
    assert m.shape == (4, 4)
    return np.ascontiguousarray(m.T, dtype=np.float32).tobytes()


def median(xs) -> float:
    return float(statistics.median(xs))


# --------------------------------------------------------------------------
# llvmpipe through EGL
# --------------------------------------------------------------------------

_MESH_VS = """
#version 330
uniform mat4 u_pv;          // projection * view (world -> clip)
in vec3 in_pos;
in vec3 in_col;
smooth out vec3 v_col;
void main() {
    gl_Position = u_pv * vec4(in_pos, 1.0);
    v_col = in_col;
}
"""

_CLIP_VS = """
#version 330
in vec4 in_clip;            // clip-space position given directly
in vec3 in_col;
smooth out vec3 v_col;
void main() {
    gl_Position = in_clip;
    v_col = in_col;
}
"""

_FS = """
#version 330
smooth in vec3 v_col;
out vec4 f_color;
void main() {
    f_color = vec4(v_col, 1.0);
}
"""


@dataclass
class GLResult:
    seconds: float                 # median of the timed repeats
    times: list                    # every timed repeat
    image: np.ndarray              # (H, W, 3) uint8, row 0 at the top
    depth: np.ndarray | None       # (H, W) float32 NDC z, +inf where empty
    extra: dict = field(default_factory=dict)


class GLScene:
    """Buffers uploaded once + a framebuffer; ``draw_once`` is the timed unit.

    Timed: clear colour + depth, one indexed draw call, ``ctx.finish()``.
    """

    def __init__(self, peer: "Llvmpipe", program, vao, width: int, height: int, buffers):
        self.peer = peer
        self.ctx = peer.ctx
        self.prog = program
        self.vao = vao
        self.width, self.height = int(width), int(height)
        self._buffers = buffers
        ctx = self.ctx
        self.color_rb = ctx.renderbuffer((self.width, self.height), components=4)
        self.depth_rb = ctx.depth_renderbuffer((self.width, self.height))
        self.fbo = ctx.framebuffer(color_attachments=[self.color_rb], depth_attachment=self.depth_rb)

    def draw_once(self) -> float:
        import moderngl
        ctx = self.ctx
        self.fbo.use()
        ctx.viewport = (0, 0, self.width, self.height)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)
        ctx.depth_func = "<"
        t0 = time.perf_counter()
        self.fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        self.vao.render(moderngl.TRIANGLES)
        ctx.finish()
        return time.perf_counter() - t0

    def read(self, with_depth: bool = True):
        """(image (H,W,3) uint8 row-0-top, depth (H,W) float32 NDC z or None)."""
        w, h = self.width, self.height
        img = np.frombuffer(self.fbo.read(components=3, dtype="f1"), dtype=np.uint8)
        img = img.reshape(h, w, 3)[::-1].copy()
        depth = None
        if with_depth:
            d = np.frombuffer(self.fbo.read(components=1, attachment=-1, dtype="f4"), dtype=np.float32)
            d = d.reshape(h, w)[::-1]
            empty = d >= 1.0                      # cleared value; LESS never writes 1.0
            depth = (2.0 * d - 1.0).astype(np.float32)   # window [0,1] -> NDC [-1,1]
            depth[empty] = np.inf
        return img, depth

    def run(self, repeats: int, warmup: int = 1, with_depth: bool = True) -> GLResult:
        for _ in range(max(0, warmup)):
            self.draw_once()
        times = [self.draw_once() for _ in range(max(1, repeats))]
        img, depth = self.read(with_depth)
        return GLResult(median(times), times, img, depth)

    def release(self):
        for obj in (self.fbo, self.color_rb, self.depth_rb, self.vao, *self._buffers):
            try:
                obj.release()
            except Exception:
                pass


class Llvmpipe:
    """Mesa llvmpipe through a headless EGL context, created once.

    `threads` sets ``LP_NUM_THREADS`` (llvmpipe's rasterizer thread count),
    which Mesa reads when the first context of the process is made; None keeps
    Mesa's default (one per CPU).  Raises :class:`PeerMissing` when moderngl,
    EGL or llvmpipe is not available.
    """

    def __init__(self, threads: int | None = None, require_llvmpipe: bool = True):
        try:
            import moderngl
        except Exception as exc:   # ImportError, or a broken binary module
            raise PeerMissing(f"moderngl not importable ({exc}); pip install .[bench]") from exc
        if threads is not None:
            os.environ["LP_NUM_THREADS"] = str(int(threads))
        try:
            self.ctx = moderngl.create_standalone_context(require=330, backend="egl")
        except Exception as exc:
            raise PeerMissing(
                f"no headless EGL OpenGL context ({exc}); "
                "apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri") from exc
        info = self.ctx.info
        self.renderer = str(info.get("GL_RENDERER", "?"))
        self.gl_version = str(info.get("GL_VERSION", "?"))
        self.threads = os.environ.get("LP_NUM_THREADS") or f"default ({os.cpu_count()} = CPUs)"
        if require_llvmpipe and "llvmpipe" not in self.renderer.lower():
            self.ctx.release()
            raise PeerMissing(f"the EGL context is not llvmpipe but {self.renderer!r}")
        self._mesh_prog = self.ctx.program(vertex_shader=_MESH_VS, fragment_shader=_FS)
        self._clip_prog = self.ctx.program(vertex_shader=_CLIP_VS, fragment_shader=_FS)

    def describe(self) -> str:
        return f"{self.renderer}; {self.gl_version}; LP_NUM_THREADS={self.threads}"

    # -- meshes -------------------------------------------------------------

    def mesh_scene(self, vertices_world, faces, colors, view, projection, width, height) -> GLScene:
        """Upload a world-space mesh once; returns a scene to time with draw_once()."""
        v = np.ascontiguousarray(vertices_world, dtype=np.float32)
        f = np.ascontiguousarray(faces, dtype=np.uint32)
        c = np.ascontiguousarray(colors, dtype=np.float32)
        if v.ndim != 2 or v.shape[1] != 3 or c.shape != v.shape or f.ndim != 2 or f.shape[1] != 3:
            raise ValueError("vertices (n,3), colors (n,3), faces (m,3) expected")
        pv = np.asarray(projection, dtype=np.float64) @ np.asarray(view, dtype=np.float64)
        self._mesh_prog["u_pv"].write(gl_mat4_bytes(pv))
        ctx = self.ctx
        vbo = ctx.buffer(v.tobytes())
        cbo = ctx.buffer(c.tobytes())
        ibo = ctx.buffer(f.tobytes())
        vao = ctx.vertex_array(self._mesh_prog,
                               [(vbo, "3f", "in_pos"), (cbo, "3f", "in_col")],
                               index_buffer=ibo, index_element_size=4)
        return GLScene(self, self._mesh_prog, vao, width, height, (vbo, cbo, ibo))

    def draw_mesh(self, vertices_world, faces, colors, view, projection, width, height,
                  repeats: int = 5, with_depth: bool = True) -> GLResult:
        """Median seconds of clear + draw + finish over `repeats` (after one warm-up).

        Returns a :class:`GLResult` (``.seconds``, ``.image`` row-0-top,
        ``.depth`` NDC z with +inf where empty).
        """
        scene = self.mesh_scene(vertices_world, faces, colors, view, projection, width, height)
        try:
            return scene.run(repeats, warmup=1, with_depth=with_depth)
        finally:
            scene.release()

    # -- fill rate ----------------------------------------------------------

    def clip_scene(self, clip, faces, colors, width, height) -> GLScene:
        """Upload clip-space vertices (n,4) directly (no matrices)."""
        ctx = self.ctx
        vbo = ctx.buffer(np.ascontiguousarray(clip, dtype=np.float32).tobytes())
        cbo = ctx.buffer(np.ascontiguousarray(colors, dtype=np.float32).tobytes())
        ibo = ctx.buffer(np.ascontiguousarray(faces, dtype=np.uint32).tobytes())
        vao = ctx.vertex_array(self._clip_prog,
                               [(vbo, "4f", "in_clip"), (cbo, "3f", "in_col")],
                               index_buffer=ibo, index_element_size=4)
        return GLScene(self, self._clip_prog, vao, width, height, (vbo, cbo, ibo))

    def fill_layers(self, n_layers: int, width: int, height: int, repeats: int = 5,
                    order: str = "back_to_front", with_depth: bool = False) -> GLResult:
        """`n_layers` full-screen Gouraud quads, depth test LESS.

        ``order="back_to_front"`` (the worst case: every layer passes the
        depth test and writes colour + depth) or ``"front_to_back"`` (every
        layer after the first fails the test).  ``result.extra["mpix_s"]`` is
        n_layers * W * H / seconds / 1e6.
        """
        clip, faces, colors = fill_layer_geometry(n_layers, order)
        scene = self.clip_scene(clip, faces, colors, width, height)
        try:
            res = scene.run(repeats, warmup=1, with_depth=with_depth)
        finally:
            scene.release()
        res.extra["mpix_s"] = n_layers * width * height / res.seconds / 1e6
        res.extra["order"] = order
        return res

    def release(self):
        try:
            self.ctx.release()
        except Exception:
            pass


def fill_layer_geometry(n_layers: int, order: str = "back_to_front"):
    """Clip coordinates of `n_layers` full-screen quads (w = 1).

    Returns (clip (4n, 4) float64, faces (2n, 3) int32, colors (4n, 3) float32)
    in draw order.  Back to front: the first quad drawn is the farthest
    (NDC z = 0.9) and the last the nearest (z = -0.9), so with depth test LESS
    every layer passes everywhere.  The same arrays feed both surfcli's
    ``rasterize`` and llvmpipe.
    """
    if order not in ("back_to_front", "front_to_back"):
        raise ValueError("order must be 'back_to_front' or 'front_to_back'")
    n = int(n_layers)
    z = np.linspace(0.9, -0.9, n) if n > 1 else np.array([0.0])
    if order == "front_to_back":
        z = z[::-1]
    corners = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    clip = np.empty((4 * n, 4))
    clip[:, :2] = np.tile(corners, (n, 1))
    clip[:, 2] = np.repeat(z, 4)
    clip[:, 3] = 1.0
    base = np.arange(n, dtype=np.int32)[:, None] * 4
    faces = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]], axis=1).reshape(-1, 3).astype(np.int32)
    k = np.arange(n)
    layer_rgb = np.stack([(k * 37 % 64) / 63.0, (k * 11 % 64) / 63.0, 1.0 - k / max(n - 1, 1)], axis=1)
    corner_gain = np.array([0.35, 0.6, 0.85, 1.0])
    colors = (np.repeat(layer_rgb, 4, axis=0) * np.tile(corner_gain, n)[:, None]).astype(np.float32)
    return clip, faces, colors


# --------------------------------------------------------------------------
# Whole processes
# --------------------------------------------------------------------------

@dataclass
class ProcResult:
    seconds: float
    peak_rss_bytes: int
    returncode: int
    stderr: str


# The child is started by a small helper process, not by the (big) benchmark
# process itself: on Linux a child's ru_maxrss starts at the high-water RSS of
# the address space it exec'd from, so spawning straight from a process that
# holds a 1M-triangle mesh would report at least that process's peak.  The
# helper (python -I -S, ~10 MB) spawns the command, waits for it with
# os.wait4 and prints wall seconds, ru_maxrss, exit code.  Its own RSS is the
# floor of what can be measured (see rss_floor()).
_SPAWNER = r"""
import os, sys, time, signal
timeout = float(sys.argv[1]) if sys.argv[1] else 0.0
cmd = sys.argv[2:]
acts = [(os.POSIX_SPAWN_OPEN, 0, os.devnull, os.O_RDONLY, 0),
        (os.POSIX_SPAWN_OPEN, 1, os.devnull, os.O_WRONLY, 0)]
killed = []
t0 = time.perf_counter()
pid = os.posix_spawnp(cmd[0], cmd, os.environ, file_actions=acts)
def on_alarm(signum, frame):
    killed.append(1)
    os.kill(pid, signal.SIGKILL)
if timeout:
    signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout)
_, status, ru = os.wait4(pid, 0)
seconds = time.perf_counter() - t0
signal.setitimer(signal.ITIMER_REAL, 0)
print(repr(seconds), ru.ru_maxrss, os.waitstatus_to_exitcode(status), len(killed))
"""


def run_once(cmd: list[str], env: dict | None = None, timeout: float | None = None,
             cwd: str | None = None) -> ProcResult:
    """Run `cmd` once; wall seconds and the child's peak RSS (``os.wait4``).

    Wall time is measured around spawn + wait4 of the command itself (the
    helper's own start-up is excluded).  stdout is discarded, stderr kept (for
    error messages and --timings).  On timeout the command (only it, by its
    pid) is killed and TimeoutError raised.
    """
    full_env = dict(os.environ)
    if env is not None:
        full_env.update(env)
    helper = [sys.executable, "-I", "-S", "-c", _SPAWNER, "" if timeout is None else repr(float(timeout))]
    with tempfile.TemporaryFile() as err:
        r = subprocess.run(helper + [str(c) for c in cmd], stdin=subprocess.DEVNULL,
                           stdout=subprocess.PIPE, stderr=err, env=full_env, cwd=cwd, text=True,
                           timeout=None if timeout is None else timeout + 60)
        err.seek(0)
        text = err.read().decode("utf-8", "replace")
    try:
        secs, maxrss_kib, rc, killed = r.stdout.split()
    except ValueError:
        raise RuntimeError(f"could not run {cmd[0]}: {text.strip()[-800:]}") from None
    if int(killed):
        raise TimeoutError(f"{os.path.basename(str(cmd[0]))} took longer than {timeout:.0f} s (killed)")
    # Linux reports ru_maxrss in KiB.
    return ProcResult(float(secs), int(maxrss_kib) * 1024, int(rc), text)


def rss_floor() -> int:
    """Smallest peak RSS run_once can report (the helper's address space), bytes."""
    return run_once(["true"]).peak_rss_bytes


def run_process(cmd: list[str], repeats: int, env: dict | None = None,
                timeout: float | None = None) -> tuple[float, int]:
    """(median wall seconds, peak RSS bytes = max over repeats) of `repeats` runs.

    Raises RuntimeError when the command fails.
    """
    times, peaks = [], []
    for _ in range(max(1, repeats)):
        r = run_once(cmd, env=env, timeout=timeout)
        if r.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd[:3])}... exited {r.returncode}: {r.stderr.strip()[-800:]}")
        times.append(r.seconds)
        peaks.append(r.peak_rss_bytes)
    return median(times), max(peaks)


# --------------------------------------------------------------------------
# gnuplot and matplotlib: the same plot as `surfcli plot "sin(x)*cos(y)"`
# --------------------------------------------------------------------------

_gnuplot_terminal_cache: dict = {}


def gnuplot_terminal(exe: str = "gnuplot") -> tuple[str, str]:
    """(terminal, note): pngcairo if gnuplot has it, else the libgd png terminal.

    Raises PeerMissing when gnuplot is not installed or has neither.
    """
    if exe in _gnuplot_terminal_cache:
        return _gnuplot_terminal_cache[exe]
    path = shutil.which(exe)
    if not path:
        raise PeerMissing("gnuplot not found; apt-get install gnuplot-nox")
    for term, note in (("pngcairo", ""),
                       ("png", "pngcairo terminal missing: fell back to the libgd 'png' terminal")):
        r = subprocess.run([path, "-e", f"set term {term}"], stdin=subprocess.DEVNULL,
                           capture_output=True, text=True)
        if r.returncode == 0 and "unknown or ambiguous terminal" not in r.stderr:
            _gnuplot_terminal_cache[exe] = (term, note)
            return term, note
    raise PeerMissing("gnuplot has neither the pngcairo nor the png terminal")


def gnuplot_version(exe: str = "gnuplot") -> str:
    path = shutil.which(exe)
    if not path:
        return "not installed"
    r = subprocess.run([path, "--version"], capture_output=True, text=True)
    return r.stdout.strip() or r.stderr.strip()


def gnuplot_script(n: int, out_png: str, terminal: str = "pngcairo", depthorder: bool = False,
                   expr: str = "sin(x)*cos(y)", size=(800, 600)) -> str:
    """gnuplot commands for the surfcli plot: an n x n pm3d surface over [-5,5]^2.

    pm3d's hidden-surface handling is its quadrangle drawing order: gnuplot's
    default ``scansautomatic`` draws the grid in a scan order it picks from
    the view (no sorting; fine for a height field), ``depthorder`` sorts all
    quadrangles by depth first (painter's algorithm).  ``set hidden3d`` does
    not apply to pm3d surfaces.
    """
    order = "depthorder" if depthorder else "scansautomatic"
    out = out_png.replace("\\", "\\\\").replace("'", "\\'")
    return "\n".join([
        f"set terminal {terminal} size {int(size[0])},{int(size[1])}",
        f"set output '{out}'",
        f"set pm3d {order}",
        f"set isosamples {n},{n}",
        f"set samples {n},{n}",
        f"splot [-5:5][-5:5] {expr} with pm3d",
        "unset output",
        "",
    ])


def gnuplot_cmd(n: int, out_png: str, depthorder: bool = False, exe: str = "gnuplot") -> tuple[list[str], str]:
    """(argv, note) running the gnuplot version of the plot, writing `out_png`."""
    term, note = gnuplot_terminal(exe)
    return [shutil.which(exe), "-e", gnuplot_script(n, out_png, term, depthorder).replace("\n", "; ")], note


_MPL_SCRIPT = r"""
import sys
import matplotlib
matplotlib.use("Agg")
import numpy as np
import matplotlib.pyplot as plt
n, out = int(sys.argv[1]), sys.argv[2]
x = np.linspace(-5.0, 5.0, n)
X, Y = np.meshgrid(x, x)
Z = np.sin(X) * np.cos(Y)
fig = plt.figure(figsize=(8, 6), dpi=100)          # 800 x 600 pixels
ax = fig.add_subplot(projection="3d")
# Default plot_surface look: one colour, lit (shade=True); every grid cell drawn.
ax.plot_surface(X, Y, Z, rstride=1, cstride=1, shade=True, antialiased=False, linewidth=0)
fig.savefig(out, dpi=100)
"""


def matplotlib_available() -> bool:
    import importlib.util
    return importlib.util.find_spec("matplotlib") is not None


def matplotlib_cmd(n: int, out_png: str) -> list[str]:
    """argv of a ``python -c`` script drawing the n x n plot_surface (Agg, 800x600)."""
    if not matplotlib_available():
        raise PeerMissing("matplotlib not installed; pip install .[bench]")
    return [sys.executable, "-c", _MPL_SCRIPT, str(int(n)), str(out_png)]


# --------------------------------------------------------------------------
# Machine description
# --------------------------------------------------------------------------

def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform
    return platform.processor() or platform.machine()


def machine_info(llvmpipe: "Llvmpipe | None" = None) -> dict:
    info = {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "python": sys.version.split()[0],
        "gnuplot": gnuplot_version(),
    }
    try:
        import numba
        info["numba"] = numba.__version__
    except Exception:
        info["numba"] = "not installed"
    if llvmpipe is None:
        try:
            llvmpipe = Llvmpipe()
            info["llvmpipe"] = llvmpipe.describe()
            llvmpipe.release()
        except PeerMissing as exc:
            info["llvmpipe"] = f"missing: {exc}"
    else:
        info["llvmpipe"] = llvmpipe.describe()
    return info
