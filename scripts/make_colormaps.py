"""Regenerate surfcli/data/colormaps.npz and surfcli/data/LICENSE-colormaps.txt from matplotlib.

Run from anywhere, with matplotlib installed (it is in the ``test`` extra)::

    python scripts/make_colormaps.py

Each map is matplotlib's own 256-entry lookup table, ``cmap(np.arange(256))``
on ``matplotlib.colormaps[name].resampled(256)``, RGB only, float64 as
matplotlib computes it; for maps that are lists of 256 colours this is exactly
their ``.colors``, which the script checks.  The archive is written with fixed
timestamps, so that running the script twice gives the same bytes.  The
licence file is the provenance below followed by the licence texts copied from
the installed matplotlib's LICENSE file.
"""

from __future__ import annotations

import importlib.metadata
import io
import os
import sys
import textwrap
import zipfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, os.pardir, "surfcli", "data")
SIZE = 256

# name -> where it comes from (matplotlib spells the names; surfcli reads them case-insensitively)
SOURCES = {
    "viridis": "Eric Firing, Nathaniel J. Smith and Stefan van der Walt (2015), CC0 1.0",
    "plasma": "Nathaniel J. Smith and Stefan van der Walt (2015), CC0 1.0",
    "inferno": "Nathaniel J. Smith and Stefan van der Walt (2015), CC0 1.0",
    "magma": "Nathaniel J. Smith and Stefan van der Walt (2015), CC0 1.0",
    "cividis": "Jamie R. Nuñez, Christopher R. Anderton and Ryan S. Renslow, \"Optimizing colormaps "
               "with consideration for color vision deficiency to enable accurate interpretation of "
               "scientific data\", PLOS ONE 13(7): e0199239 (2018), doi:10.1371/journal.pone.0199239",
    "turbo": "Anton Mikhailov, \"Turbo, An Improved Rainbow Colormap for Visualization\" (Google AI, "
             "2019); Copyright 2019 Google LLC, Apache License 2.0 (text below)",
    "coolwarm": "Kenneth Moreland, \"Diverging Color Maps for Scientific Visualization\" (2009), "
                "CoolWarmFloat33.csv, http://www.kennethmoreland.com/color-maps/",
    "gray": "matplotlib (linear black to white)",
    "gnuplot": "gnuplot's default pm3d palette, `set palette rgbformulae 7,5,15`: "
               "red sqrt(x), green x^3, blue sin(2 pi x), each clipped to [0, 1]; as evaluated by matplotlib",
    "gnuplot2": "gnuplot's `set palette rgbformulae 30,31,32` (black-blue-violet-yellow-white); "
                "as evaluated by matplotlib",
    "jet": "matplotlib (after MATLAB's jet)",
    "hot": "matplotlib (after MATLAB's hot)",
    "terrain": "matplotlib",
    "cubehelix": "Dave A. Green, \"A colour scheme for the display of astronomical intensity images\", "
                 "Bull. Astr. Soc. India 39, 289 (2011); matplotlib's default parameters",
    "RdBu": "ColorBrewer, Cynthia Brewer, Mark Harrower and The Pennsylvania State University, "
            "Apache License 2.0 (text below)",
    "Spectral": "ColorBrewer, Cynthia Brewer, Mark Harrower and The Pennsylvania State University, "
                "Apache License 2.0 (text below)",
}


def tables(matplotlib) -> dict[str, np.ndarray]:
    """name -> (256, 3) float64, as matplotlib looks them up."""
    from matplotlib.colors import ListedColormap
    out = {}
    for name in sorted(SOURCES, key=str.lower):
        cmap = matplotlib.colormaps[name]
        if cmap.N != SIZE:
            sys.exit(f"{name}: matplotlib's table has {cmap.N} entries, not {SIZE}")
        rgba = cmap.resampled(SIZE)(np.arange(SIZE))
        if not np.array_equal(rgba, cmap(np.arange(SIZE))) or not np.all(rgba[:, 3] == 1):
            sys.exit(f"{name}: resampled({SIZE}) is not the map itself, or not opaque")
        if isinstance(cmap, ListedColormap) and not np.array_equal(rgba[:, :3], np.asarray(cmap.colors, float)):
            sys.exit(f"{name}: the sampled table differs from the listed colours")
        out[name] = np.ascontiguousarray(rgba[:, :3], dtype=np.float64)
    return out


def write_npz(path: str, arrays: dict[str, np.ndarray]) -> None:
    """np.savez_compressed's layout (one NAME.npy per array), with fixed timestamps."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, array in arrays.items():
            npy = io.BytesIO()
            np.lib.format.write_array(npy, array, allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(info, npy.getvalue(), compresslevel=9)
    with open(path, "wb") as f:
        f.write(buffer.getvalue())


def matplotlib_licence() -> str:
    """The text of the installed matplotlib's LICENSE file (its own licence, then bundled ones)."""
    dist = importlib.metadata.distribution("matplotlib")
    for file in dist.files or ():
        if file.name.startswith("LICENSE") and ".dist-info" in str(file):
            text = file.read_text(encoding="utf-8")
            if text.startswith("License agreement for matplotlib"):
                return text
    sys.exit("the installed matplotlib has no LICENSE file in its metadata")


def sections(text: str) -> tuple[str, dict[str, str]]:
    """matplotlib's own licence (before the first '----' line), and each bundled
    component's block by its 'Name:' (header lines dropped, two-space indent removed)."""
    own, _, rest = text.partition("\n----\n")
    blocks, name, lines = {}, None, []
    for line in rest.splitlines() + ["Name: (end)"]:
        if line.startswith("Name: "):
            if name is not None:
                blocks[name] = "\n".join(lines).strip("\n")
            name, lines = line[len("Name: "):].strip(), []
        elif name is not None and not line.startswith(("Files: ", "Description: ", "License: ")):
            lines.append(line[2:] if line.startswith("  ") else line)
    return own.strip() + "\n", blocks


def licence_text(matplotlib) -> str:
    own, blocks = sections(matplotlib_licence())
    apache = next((b for b in blocks.values() if "TERMS AND CONDITIONS FOR USE, REPRODUCTION" in b), None)
    brewer = blocks.get("ColorBrewer Color Schemes")
    if apache is None or brewer is None:
        sys.exit("matplotlib's LICENSE no longer has the Apache-2.0 text or the ColorBrewer notice")
    width = max(map(len, SOURCES))
    lines = [
        "The colour maps in colormaps.npz",
        "================================",
        "",
        f"Each map is a 256 x 3 float64 table: matplotlib {matplotlib.__version__}'s own lookup table for",
        "the map, cmap.resampled(256)(numpy.arange(256)) with the alpha column (all 1)",
        "dropped, written by surfcli's scripts/make_colormaps.py.  No value was changed.",
        "Where each map comes from:",
        "",
    ]
    for name in sorted(SOURCES, key=str.lower):
        lines += textwrap.wrap(SOURCES[name], 80, initial_indent=f"  {name:<{width}}  ",
                               subsequent_indent=" " * (width + 4), break_on_hyphens=False)
    lines += [
        "",
        "matplotlib defines or distributes every map here, under its licence, below.",
        "viridis, plasma, inferno and magma are dedicated to the public domain",
        "(CC0 1.0, https://creativecommons.org/publicdomain/zero/1.0/); their authors",
        "ask for credit.  turbo and the ColorBrewer maps (RdBu, Spectral) are under",
        "the Apache License 2.0, whose text is at the end of this file.",
        "",
        "",
        "matplotlib's licence",
        "--------------------",
        "",
        own,
        "",
        "ColorBrewer",
        "-----------",
        "",
        brewer,
        "",
        "",
        "Turbo",
        "-----",
        "",
        "Copyright 2019 Google LLC.",
        "SPDX-License-Identifier: Apache-2.0",
        "Author: Anton Mikhailov",
        "",
        "",
        "Apache License 2.0 (turbo, ColorBrewer)",
        "---------------------------------------",
        "",
        apache,
        "",
    ]
    return "\n".join(lines)


def main() -> int:
    import matplotlib
    os.makedirs(DATA, exist_ok=True)
    arrays = tables(matplotlib)
    npz = os.path.join(DATA, "colormaps.npz")
    write_npz(npz, arrays)
    with open(os.path.join(DATA, "LICENSE-colormaps.txt"), "w", encoding="utf-8") as f:
        f.write(licence_text(matplotlib))
    print(f"wrote {len(arrays)} maps ({os.path.getsize(npz)} bytes) from matplotlib {matplotlib.__version__}: "
          + ", ".join(arrays))
    return 0


if __name__ == "__main__":
    sys.exit(main())
