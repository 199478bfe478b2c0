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
