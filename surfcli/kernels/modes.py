"""How the resolve turns a sample into a colour (shared by the kernels and their callers).

A module of plain constants, so that callers need not import a kernel module
(and with it Numba) to name them.
"""

MODE_VARYINGS = 0      # colour = varyings[..., :3] (Gouraud)
MODE_FACE = 1          # colour = per-face colour of the sample's side (flat)
MODE_CONSTANT = 2      # colour = one colour per side (unlit)
