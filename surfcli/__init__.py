"""surfcli: render function graphs, parametric surfaces and triangle meshes into images.

The Python API (see :mod:`surfcli.api`)::

    import surfcli
    frame = surfcli.plot("sin(x)*cos(y)", shade="gouraud")   # or param(), render_file(), render_mesh()
    frame.color      # (H, W, 3) uint8
    frame.depth      # (H, W) float32 eye-space depth, +inf where empty
    frame.save("surface.png")
    frames = surfcli.turntable("plot", "sin(x)*cos(y)", frames=36, output="spin.gif")
"""

__version__ = "0.1.0"

from .api import (Camera, Frame, Mesh, MeshError, RenderSettings, load, param, plot,  # noqa: F401
                  read_camera, render_file, render_mesh, save, settings_from, turntable)


def __getattr__(name):
    # surfcli.batch: the module surfcli/batch.py, callable as surfcli.batch(inputs, outdir, ...)
    # (imported on first use, so that `import surfcli` stays light)
    if name == "batch":
        import importlib
        return importlib.import_module(".batch", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
