import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="session")
def rasterize(request):
    """``surfcli.raster.rasterize``, imported lazily so that the reference's
    self-tests run even while the kernel is missing or broken.

    Parametrized indirectly with "exact" (see ``CLIPPERS`` in test_raster.py),
    every face that needs clipping goes through the exact clipper
    (surfcli.exactclip) instead of the kernels' float one.
    """
    from surfcli.raster import rasterize as fn
    if getattr(request, "param", "float") == "exact":
        import surfcli.exactclip as exactclip

        def exact(*args, **kw):
            saved = exactclip.FAR_RATIO, exactclip.MAX_EXACT_FACES
            exactclip.FAR_RATIO, exactclip.MAX_EXACT_FACES = 0.0, 1 << 30
            try:
                res = fn(*args, **kw)
            finally:
                exactclip.FAR_RATIO, exactclip.MAX_EXACT_FACES = saved
            assert res.stats["exact_clipped"] == res.stats["clipped"], "a clipped face missed the exact clipper"
            return res
        return exact
    return fn
