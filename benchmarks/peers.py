"""Peer drivers for the surfcli benchmarks.

Everything here measures *other* software doing the same job as surfcli, so
that each benchmark can run our side and the peer side in one run, on the
same (shared, noisy) machine, alternating, and print ratios.

* :class:`Llvmpipe` - Mesa's software OpenGL rasterizer through a headless EGL
  context (moderngl).  ``draw_mesh`` is the same work as surfcli's "raster"
  stage (transform, clip, triangle setup, z-buffered rasterization and a
  Gouraud fill of per-vertex colours); ``fill_layers`` measures raw
  depth-tested fill rate.  ``phong_scene`` runs surfcli's lighting model
  (``surfcli/kernels/lighting.py``) per fragment in GLSL; ``texture_scene``
  draws a textured mesh from surfcli's own mip pyramid (unlit, or Gouraud
  with the same model per vertex).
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

import argparse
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402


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


_BLEND_FS = """
#version 330
uniform float u_alpha;
smooth in vec3 v_col;
out vec4 f_color;
void main() {
    f_color = vec4(v_col, u_alpha);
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
        self.background = (0.0, 0.0, 0.0)

    def _bind(self) -> None:
        """State to set before each draw, outside the timed part (none here)."""

    def draw_once(self) -> float:
        import moderngl
        ctx = self.ctx
        self._bind()
        self.fbo.use()
        ctx.viewport = (0, 0, self.width, self.height)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)
        ctx.depth_func = "<"
        t0 = time.perf_counter()
        self.fbo.clear(*self.background, 1.0, depth=1.0)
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


def argument_parser(doc: str) -> argparse.ArgumentParser:
    """The options every side-by-side llvmpipe benchmark has: --repeats, --threads, --size."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--threads", type=int, default=None,
                    help="threads for both sides (ours: threads=, llvmpipe: LP_NUM_THREADS); default: all cores")
    ap.add_argument("--size", default="1920x1080")
    return ap


def open_sides(surfcli, why: str, threads, res: dict) -> "tuple[Llvmpipe | None, bool]":
    """Report both sides of an llvmpipe benchmark: surfcli (the module, or None and why it is
    skipped, kept in res["ours_skipped"]) and the peer from :func:`open_llvmpipe`.  Returns
    (the peer or None, whether there is anything to run)."""
    if surfcli is None:
        common.skip_ours(why)
        res["ours_skipped"] = why
    else:
        print(f"surfcli: {Path(surfcli.__file__).parent}; {kernels_line()}")
    lp = open_llvmpipe(threads, res)
    if surfcli is None and lp is None:
        print("nothing to run")
        return lp, False
    return lp, True


def open_llvmpipe(threads, res: dict) -> "Llvmpipe | None":
    """The llvmpipe peer, its description printed and kept in res["peer"]; None (and
    res["peer_skipped"]) when it cannot be had."""
    try:
        lp = Llvmpipe(threads=threads)
    except PeerMissing as exc:
        print(f"[skip] llvmpipe: {exc}")
        res["peer_skipped"] = str(exc)
        return None
    print(f"peer: {lp.describe()}")
    res["peer"] = lp.describe()
    return lp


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

    def blend_scene(self, clip, faces, colors, alpha: float, width, height, background=(1.0, 1.0, 1.0)) -> "GLScene":
        """Clip-space triangles drawn in the given order with ordinary alpha blending
        (SRC_ALPHA, ONE_MINUS_SRC_ALPHA), no depth test: the cheapest correct method for layers
        that are already sorted back to front.  ``draw_once`` times clear + draw + finish."""
        prog = self._program("blend", _CLIP_VS, _BLEND_FS)
        prog["u_alpha"].value = float(alpha)
        ctx = self.ctx
        vbo = ctx.buffer(np.ascontiguousarray(clip, dtype=np.float32).tobytes())
        cbo = ctx.buffer(np.ascontiguousarray(colors, dtype=np.float32).tobytes())
        ibo = ctx.buffer(np.ascontiguousarray(faces, dtype=np.uint32).tobytes())
        vao = ctx.vertex_array(prog, [(vbo, "4f", "in_clip"), (cbo, "3f", "in_col")],
                               index_buffer=ibo, index_element_size=4)
        scene = BlendGLScene(self, prog, vao, width, height, (vbo, cbo, ibo))
        scene.background = tuple(background)
        return scene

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

    # -- surfcli's lighting model and textures ------------------------------

    def _program(self, key: str, vertex_shader: str, fragment_shader: str):
        """Compile a shader pair once per context (cached by `key`)."""
        progs = self.__dict__.setdefault("_progs", {})
        if key not in progs:
            progs[key] = self.ctx.program(vertex_shader=vertex_shader, fragment_shader=fragment_shader)
        return progs[key]

    def phong_scene(self, vertices_world, normals_world, faces, view, projection, lights_eye,
                    front, back, ks: float, shininess: float, width: int, height: int,
                    ortho: bool = False, background=(0.0, 0.0, 0.0)) -> "ShadedGLScene":
        """The lighting model per fragment (Phong shading, Blinn-Phong highlights), as GLSL.

        lights_eye: (L, 12) eye-space light table (``surfcli.shading.eye_space_table``);
        front / back: the outer / inner side's base colour c0 (3,);
        ks, shininess: KS and P.  Vertex normals (unit, outer side) and
        eye-space positions are interpolated perspective-correctly; each
        fragment renormalises the normal and flips it on back faces
        (``gl_FrontFacing``).  See :data:`_PHONG_FS`.
        """
        prog = self._program("phong", _PHONG_VS, _PHONG_FS)
        uniforms = _view_uniforms(view, projection)
        uniforms.update(_light_uniforms(prog, lights_eye, ks, shininess, ortho))
        uniforms["u_front"] = _vec_bytes(front, 3)
        uniforms["u_back"] = _vec_bytes(back, 3)
        ctx = self.ctx
        vbo = ctx.buffer(_f32(vertices_world, 3).tobytes())
        nbo = ctx.buffer(_f32(normals_world, 3).tobytes())
        ibo = ctx.buffer(np.ascontiguousarray(faces, dtype=np.uint32).tobytes())
        vao = ctx.vertex_array(prog, [(vbo, "3f", "in_pos"), (nbo, "3f", "in_nrm")],
                               index_buffer=ibo, index_element_size=4)
        return ShadedGLScene(self, prog, vao, width, height, (vbo, nbo, ibo), uniforms=uniforms,
                             background=background)

    def mip_texture(self, texels, levels, filter: str = "trilinear", wrap: str = "repeat"):
        """A GL texture holding exactly the given mip levels (surfcli's pyramid).

        texels (N, 4) uint8 and levels (L, 3) rows (offset, width, height),
        every level row-major with row 0 = the top of the image
        (``surfcli.texture.pyramid``); given only level 0, GL's
        ``glGenerateMipmap`` makes the others.  GL's row 0 is the bottom, so each
        level is uploaded upside down: GL row r of a level h high is image
        row h - 1 - r, which is how surfcli samples too.  The level sizes
        are GL's (max(1, w // 2) x max(1, h // 2), down to 1x1), so the
        texture is mipmap-complete.  filter: "nearest" (GL_NEAREST),
        "bilinear" (GL_LINEAR), "trilinear" (GL_LINEAR_MIPMAP_LINEAR
        minification, GL_LINEAR magnification); wrap: "repeat" or "clamp".
        """
        import moderngl
        texels = np.ascontiguousarray(texels, dtype=np.uint8)
        levels = np.asarray(levels, dtype=np.int64).reshape(-1, 3)

        def level(k):
            off, w, h = (int(x) for x in levels[k])
            return texels[off:off + w * h].reshape(h, w, 4)[::-1].tobytes(), (w, h)

        data, size = level(0)
        tex = self.ctx.texture(size, 4, data, alignment=1)
        if len(levels) == 1:
            tex.build_mipmaps()                          # one level given: GL makes the rest (glGenerateMipmap)
        else:
            tex.build_mipmaps(0, len(levels) - 1)       # allocates levels 1..L-1 (overwritten next)
            for k in range(1, len(levels)):
                data, size = level(k)
                if (max(1, tex.width >> k), max(1, tex.height >> k)) != size:
                    raise ValueError(f"mip level {k} is {size}, not GL's size for a {tex.size} texture")
                tex.write(data, level=k, alignment=1)
        filters = {"nearest": (moderngl.NEAREST, moderngl.NEAREST),
                   "bilinear": (moderngl.LINEAR, moderngl.LINEAR),
                   "trilinear": (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)}
        tex.filter = filters[filter]
        tex.repeat_x = tex.repeat_y = (wrap == "repeat")
        tex.anisotropy = 1.0                         # GL's isotropic LOD, as surfcli
        return tex

    def texture_scene(self, vertices_world, uv, faces, view, projection, texels, levels, material_rgb,
                      width: int, height: int, filter: str = "trilinear", wrap: str = "repeat",
                      normals_world=None, lights_eye=None, ks: float = 0.0, shininess: float = 1.0,
                      ortho: bool = False, background=(0.0, 0.0, 0.0)) -> "ShadedGLScene":
        """A mesh with one texture: c0 = texel x material colour.

        uv (n, 2) OBJ/GL convention (t up).  Without lights the fragment's
        colour is c0 (``--shade none``).  With `normals_world` and
        `lights_eye` it is Gouraud as surfcli does it for a base colour that
        varies per sample: the vertex shader evaluates the lighting model at
        each vertex for both sides and clamps D and S to [0, 1]; the fragment
        takes the visible side's interpolated D and S and writes
        clamp(D c0 + S) (OpenGL's separate specular colour).
        """
        lit = lights_eye is not None
        if lit and normals_world is None:
            raise ValueError("a lit texture scene needs normals_world")
        key = "texture_lit" if lit else "texture"
        defines = "#define LIT\n" if lit else ""
        prog = self._program(key, _TEXTURE_VS.replace("//DEFINES\n", defines),
                             _TEXTURE_FS.replace("//DEFINES\n", defines))
        uniforms = _view_uniforms(view, projection)
        uniforms["u_mat"] = _vec_bytes(material_rgb, 3)
        uniforms["u_tex"] = np.int32(0).tobytes()
        if lit:
            uniforms.update(_light_uniforms(prog, lights_eye, ks, shininess, ortho))
        ctx = self.ctx
        tex = self.mip_texture(texels, levels, filter, wrap)
        vbo = ctx.buffer(_f32(vertices_world, 3).tobytes())
        tbo = ctx.buffer(_f32(uv, 2).tobytes())
        ibo = ctx.buffer(np.ascontiguousarray(faces, dtype=np.uint32).tobytes())
        content = [(vbo, "3f", "in_pos"), (tbo, "2f", "in_uv")]
        buffers = [vbo, tbo, ibo]
        if lit:
            nbo = ctx.buffer(_f32(normals_world, 3).tobytes())
            content.append((nbo, "3f", "in_nrm"))
            buffers.append(nbo)
        vao = ctx.vertex_array(prog, content, index_buffer=ibo, index_element_size=4)
        return ShadedGLScene(self, prog, vao, width, height, tuple(buffers), uniforms=uniforms,
                             textures=(tex,), background=background)

    def release(self):
        try:
            self.ctx.release()
        except Exception:
            pass


class BlendGLScene(GLScene):
    """A GLScene drawn with alpha blending on and the depth test off (see Llvmpipe.blend_scene)."""

    def draw_once(self) -> float:
        import moderngl
        ctx = self.ctx
        self.fbo.use()
        ctx.viewport = (0, 0, self.width, self.height)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        t0 = time.perf_counter()
        self.fbo.clear(*self.background, 1.0, depth=1.0)
        self.vao.render(moderngl.TRIANGLES)
        ctx.finish()
        seconds = time.perf_counter() - t0
        ctx.disable(moderngl.BLEND)
        return seconds


class ShadedGLScene(GLScene):
    """A :class:`GLScene` with its own uniforms, textures and clear colour.

    Programs are shared per context, so the scene keeps its uniform values
    and sets them (and binds its textures to units 0, 1, ...) before every
    draw, outside the timed part.  Timed, as for :class:`GLScene`: clear
    colour + depth, one indexed draw call, ``ctx.finish()``.
    """

    def __init__(self, peer, program, vao, width, height, buffers, uniforms=None, textures=(),
                 background=(0.0, 0.0, 0.0)):
        super().__init__(peer, program, vao, width, height, buffers)
        self.uniforms = dict(uniforms or {})
        self.textures = tuple(textures)
        self.background = tuple(float(c) for c in background[:3])

    def _bind(self) -> None:
        for name, data in self.uniforms.items():
            if name in self.prog:                  # the compiler may drop an unused uniform
                self.prog[name].write(data)
        for unit, tex in enumerate(self.textures):
            tex.use(unit)

    def release(self):
        super().release()
        for tex in self.textures:
            try:
                tex.release()
            except Exception:
                pass


# The lighting model of surfcli/kernels/lighting.py (_light_sum), in GLSL, for
# a point x (eye space) with the unit normal n of its visible side and the unit
# vector v toward the eye.  Lights come as the eye-space light table, one
# uniform array per column group (rows: kind, I0, r, g, b, ex, ey, ez, px, py,
# pz, min_distance):
#   kind 0 ambient:        D += I0 c
#   kind 1 directional:    e = dir,            I = I0
#   kind 2 point:          e = (p - x) / d,    I = I0 / d^2,  d^2 >= min_distance^2
#   kind 3 parallel-point: e = dir, d = <p - x, e>, I = I0 / d^2 (d >= min_distance), none for d <= 0
# and for the lamps, when <e, n> > 0:
#   D += I c <e, n>
#   S += I c KS max(0, <n, h>)^P,  h = normalize(e + v)
MAX_GL_LIGHTS = 16

_LIGHT_GLSL = """
const int MAXL = %d;
uniform int u_nlights;
uniform int u_kind[MAXL];
uniform float u_i0[MAXL];
uniform vec3 u_lcol[MAXL];
uniform vec3 u_ldir[MAXL];
uniform vec3 u_lpos[MAXL];
uniform float u_lmin[MAXL];
uniform float u_ks;
uniform float u_shininess;
uniform int u_ortho;

vec3 toward_eye(vec3 x) {                  // v: unit vector from x toward the eye
    if (u_ortho == 1) return vec3(0.0, 0.0, 1.0);
    float r = length(x);
    return r > 0.0 ? -x / r : vec3(0.0);
}

void light_sum(vec3 x, vec3 n, vec3 v, out vec3 D, out vec3 S) {
    D = vec3(0.0);
    S = vec3(0.0);
    for (int i = 0; i < u_nlights; ++i) {
        vec3 c = u_lcol[i];
        float i0 = u_i0[i];
        int kind = u_kind[i];
        if (kind == 0) {                   // ambient
            D += i0 * c;
            continue;
        }
        float dmin = max(u_lmin[i], 1e-30);
        vec3 e;
        float I;
        if (kind == 1) {                   // directional
            e = u_ldir[i];
            I = i0;
        } else if (kind == 2) {            // point: inverse-square falloff
            vec3 t = u_lpos[i] - x;
            float d2 = max(dot(t, t), dmin * dmin);
            float d = sqrt(d2);
            e = t / d;
            I = i0 / d2;
        } else {                           // parallel-point: falloff with the distance to the plane
            e = u_ldir[i];
            float d = dot(u_lpos[i] - x, e);
            if (d <= 0.0) continue;
            d = max(d, dmin);
            I = i0 / (d * d);
        }
        float s = I * dot(e, n);
        if (s > 0.0) {
            D += s * c;
            if (u_ks > 0.0) {
                vec3 h = e + v;
                float hn = length(h);
                if (hn > 0.0) {
                    float ch = dot(n, h) / hn;
                    if (ch > 0.0) S += (I * u_ks * pow(ch, u_shininess)) * c;
                }
            }
        }
    }
}
""" % MAX_GL_LIGHTS

_PHONG_VS = """
#version 330
uniform mat4 u_pv;          // projection * view (world -> clip)
uniform mat4 u_view;        // world -> eye
in vec3 in_pos;
in vec3 in_nrm;
smooth out vec3 v_pos;      // eye space
smooth out vec3 v_nrm;      // eye space, outer side, not unit after interpolation
void main() {
    gl_Position = u_pv * vec4(in_pos, 1.0);
    v_pos = (u_view * vec4(in_pos, 1.0)).xyz;
    v_nrm = mat3(u_view) * in_nrm;
}
"""

_PHONG_FS = """
#version 330
""" + _LIGHT_GLSL + """
uniform vec3 u_front;       // c0 of the outer side
uniform vec3 u_back;        // c0 of the inner side
smooth in vec3 v_pos;
smooth in vec3 v_nrm;
out vec4 f_color;
void main() {
    float len = length(v_nrm);
    vec3 n = len > 0.0 ? v_nrm / len : vec3(0.0);   // renormalised interpolated normal
    vec3 c0 = u_front;
    if (!gl_FrontFacing) {                          // the inner side is visible: n_s = -n
        n = -n;
        c0 = u_back;
    }
    vec3 D, S;
    light_sum(v_pos, n, toward_eye(v_pos), D, S);
    f_color = vec4(clamp(D * c0 + S, 0.0, 1.0), 1.0);
}
"""

_TEXTURE_VS = """
#version 330
//DEFINES
uniform mat4 u_pv;
uniform mat4 u_view;
in vec3 in_pos;
in vec2 in_uv;
smooth out vec2 v_uv;
#ifdef LIT
""" + _LIGHT_GLSL + """
in vec3 in_nrm;
smooth out vec3 v_df;       // clamped D and S of the outer side
smooth out vec3 v_sf;
smooth out vec3 v_db;       // and of the inner side (normal -n)
smooth out vec3 v_sb;
#endif
void main() {
    gl_Position = u_pv * vec4(in_pos, 1.0);
    v_uv = in_uv;
#ifdef LIT
    vec3 x = (u_view * vec4(in_pos, 1.0)).xyz;
    vec3 n = normalize(mat3(u_view) * in_nrm);
    vec3 v = toward_eye(x);
    vec3 D, S;
    light_sum(x, n, v, D, S);
    v_df = clamp(D, 0.0, 1.0);
    v_sf = clamp(S, 0.0, 1.0);
    light_sum(x, -n, v, D, S);
    v_db = clamp(D, 0.0, 1.0);
    v_sb = clamp(S, 0.0, 1.0);
#endif
}
"""

_TEXTURE_FS = """
#version 330
//DEFINES
uniform sampler2D u_tex;
uniform vec3 u_mat;         // the material's colour factor (MTL Kd)
smooth in vec2 v_uv;
#ifdef LIT
smooth in vec3 v_df;
smooth in vec3 v_sf;
smooth in vec3 v_db;
smooth in vec3 v_sb;
#endif
out vec4 f_color;
void main() {
    vec3 c0 = texture(u_tex, v_uv).rgb * u_mat;
#ifdef LIT
    vec3 D = gl_FrontFacing ? v_df : v_db;
    vec3 S = gl_FrontFacing ? v_sf : v_sb;
    f_color = vec4(clamp(D * c0 + S, 0.0, 1.0), 1.0);
#else
    f_color = vec4(c0, 1.0);
#endif
}
"""


def _f32(a, cols: int) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float32)
    if a.ndim != 2 or a.shape[1] != cols:
        raise ValueError(f"expected an (n, {cols}) array, got {a.shape}")
    return a


def _vec_bytes(v, n: int) -> bytes:
    return np.ascontiguousarray(np.asarray(v, dtype=np.float64).reshape(-1)[:n], dtype=np.float32).tobytes()


def _view_uniforms(view, projection) -> dict:
    view = np.asarray(view, dtype=np.float64)
    pv = np.asarray(projection, dtype=np.float64) @ view
    return {"u_pv": gl_mat4_bytes(pv), "u_view": gl_mat4_bytes(view)}


def _light_uniforms(prog, table, ks: float, shininess: float, ortho: bool) -> dict:
    """Uniform bytes of the light arrays of :data:`_LIGHT_GLSL` from an (L, 12) light table.

    Each array is written for the length the linked program reports (padded
    with zeros), and only for the uniforms it kept."""
    table = np.asarray(table, dtype=np.float64).reshape(-1, 12)
    if len(table) > MAX_GL_LIGHTS:
        raise ValueError(f"at most {MAX_GL_LIGHTS} lights in the GLSL peer, got {len(table)}")
    columns = {"u_kind": (table[:, 0:1], np.int32), "u_i0": (table[:, 1:2], np.float32),
               "u_lcol": (table[:, 2:5], np.float32), "u_ldir": (table[:, 5:8], np.float32),
               "u_lpos": (table[:, 8:11], np.float32), "u_lmin": (table[:, 11:12], np.float32)}
    out = {"u_nlights": np.int32(len(table)).tobytes(), "u_ks": np.float32(ks).tobytes(),
           "u_shininess": np.float32(shininess).tobytes(), "u_ortho": np.int32(1 if ortho else 0).tobytes()}
    for name, (cols, dtype) in columns.items():
        if name not in prog:
            continue
        length = max(1, int(getattr(prog[name], "array_length", 1)))
        a = np.zeros((length, cols.shape[1]), dtype=dtype)
        k = min(length, len(cols))
        a[:k] = np.rint(cols[:k]) if dtype is np.int32 else cols[:k]
        out[name] = a.tobytes()
    return out


def default_rig_eye() -> np.ndarray:
    """A stand-in for surfcli's default lights as an eye-space (3, 12) light table.

    For runs without surfcli (``--peer-only``): ambient 0.25, a key light
    from dir (-0.4, 0.6, 1) with I0 0.7 and a fill light from (1, -0.2, 0.6)
    with I0 0.25, all white (surfcli.shading.default_lights).  With surfcli
    the benchmarks take the table the render itself used instead.
    """
    def row(kind, i0, d=(0.0, 0.0, 0.0)):
        d = np.asarray(d, dtype=np.float64)
        n = np.linalg.norm(d)
        return [kind, i0, 1.0, 1.0, 1.0, *(d / n if n else d), 0.0, 0.0, 0.0, 0.0]
    return np.array([row(0, 0.25), row(1, 0.7, (-0.4, 0.6, 1.0)), row(1, 0.25, (1.0, -0.2, 0.6))])


def kernels_line() -> str:
    """Which machine code surfcli's kernels run from ("aot", or "jit" and why), for the output."""
    try:
        from surfcli.kernels import registry
        ns = registry.get()
    except Exception as exc:
        return f"kernels: unknown ({type(exc).__name__}: {exc})"
    reason = getattr(ns, "reason", "")
    return f"kernels: {getattr(ns, 'kind', '?')}" + (f" ({reason})" if reason else "")


def image_agreement(ours_rgb, ours_cov, peer_rgb, peer_cov) -> tuple[dict, np.ndarray | None]:
    """How far two renderings of the same scene agree: (stats, difference image).

    ours_rgb / peer_rgb (H, W, 3) uint8, ours_cov / peer_cov (H, W) bool
    (drawn pixels).  stats: ``coverage_iou`` (of the drawn pixels), the
    covered pixel counts, and for the pixels both drew -- all of them
    (``colour_diff_all``) and the interior ones, drawn by both in the whole
    3x3 neighbourhood (``colour_diff_interior``: silhouette pixels, where the
    rasterizers may pick different triangles, left out) -- the mean
    |difference| per channel (of 255), the 99th percentile and maximum of each
    pixel's largest channel difference, and the fractions of pixels off by
    more than 2 and more than 8.  The image is that largest difference times
    16 as grey (black where not both drew), or None when nothing overlaps.
    """
    ours_cov = np.asarray(ours_cov, dtype=bool)
    peer_cov = np.asarray(peer_cov, dtype=bool)
    both = ours_cov & peer_cov
    union = ours_cov | peer_cov
    stats = {"coverage_iou": float(both.sum() / max(union.sum(), 1)),
             "ours_covered_px": int(ours_cov.sum()), "peer_covered_px": int(peer_cov.sum())}
    if not both.any():
        return stats, None
    full = np.abs(np.asarray(ours_rgb).astype(np.int16) - np.asarray(peer_rgb).astype(np.int16))
    diff = full.max(axis=2)                 # each pixel's largest channel difference
    h, w = both.shape
    pad = np.pad(both, 1)
    interior = np.ones_like(both)
    for dy in range(3):
        for dx in range(3):
            interior &= pad[dy:dy + h, dx:dx + w]
    for label, mask in (("all", both), ("interior", interior)):
        if not mask.any():
            continue
        px = diff[mask]
        stats[f"colour_diff_{label}"] = {
            "pixels": int(mask.sum()), "mean": float(full[mask].mean()), "p99": float(np.percentile(px, 99)),
            "max": int(px.max()), "over_2": float((px > 2).mean()), "over_8": float((px > 8).mean())}
    image = np.clip(diff * 16, 0, 255).astype(np.uint8)
    image[~both] = 0
    return stats, np.repeat(image[:, :, None], 3, axis=2)


def agreement_lines(stats: dict) -> list[str]:
    """The lines a benchmark prints for :func:`image_agreement`'s stats."""
    lines = [f"covered pixels: ours {stats['ours_covered_px']:,}, llvmpipe {stats['peer_covered_px']:,}; "
             f"coverage IoU {stats['coverage_iou']:.4f}"]
    for label in ("all", "interior"):
        r = stats.get(f"colour_diff_{label}")
        if r:
            lines.append(f"|colour difference| where both drew ({label}, {r['pixels']:,} px): "
                         f"mean {r['mean']:.3f}/255, 99th percentile {r['p99']:.0f}, max {r['max']}; "
                         f"pixels off by > 2: {r['over_2']:.3%}, by > 8: {r['over_8']:.3%}")
    return lines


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
