import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="session")
def rasterize():
    """``surfcli.raster.rasterize``, imported lazily so that the reference's
    self-tests run even while the kernel is missing or broken."""
    from surfcli.raster import rasterize as fn
    return fn
