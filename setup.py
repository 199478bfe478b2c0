"""Build hook only: every piece of metadata lives in pyproject.toml.

It adds one optional extension, ``surfcli.kernels._aot``: the Numba kernels
compiled ahead of time by ``numba.pycc`` (see surfcli/kernels/aot.py).  The
compile runs in a child process of the build environment's Python, so that
any failure, even a crash, only costs the speed-up: the install goes on
without the extension and surfcli uses Numba's JIT.  Set SURFCLI_NO_AOT=1 to
skip it; SURFCLI_AOT_CPU=host to tune for the build machine's CPU.
"""

import os
import shutil
import subprocess
import sys
import tempfile
import time

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

AOT_EXTENSION = "surfcli.kernels._aot"
HERE = os.path.dirname(os.path.abspath(__file__))
BUILD_TIMEOUT = 1800                     # seconds

# Runs surfcli.kernels.aot.main without executing surfcli/__init__.py, which
# imports the whole package (and its runtime dependencies, absent from the
# isolated build environment): an empty "surfcli" package stands in for it.
_CHILD = """
import os, sys, types
root, output = sys.argv[1], sys.argv[2]
package = types.ModuleType("surfcli")
package.__path__ = [os.path.join(root, "surfcli")]
package.__file__ = os.path.join(root, "surfcli", "__init__.py")
sys.modules["surfcli"] = package
from surfcli.kernels import aot
sys.exit(aot.main([output]))
"""


def _warn(message):
    print(f"warning: {message}", file=sys.stderr, flush=True)


class build_ext_with_aot(build_ext):
    def build_extension(self, ext):
        if ext.name != AOT_EXTENSION:
            return super().build_extension(ext)
        if os.environ.get("SURFCLI_NO_AOT", "").strip() == "1":
            _warn("SURFCLI_NO_AOT=1: not compiling the kernels ahead of time (surfcli will use the JIT)")
            return None
        output = os.path.abspath(self.get_ext_fullpath(ext.name))
        os.makedirs(os.path.dirname(output), exist_ok=True)
        if os.path.exists(output):
            os.remove(output)
        cache = tempfile.mkdtemp(prefix="surfcli-aot-numba-cache-")
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)   # keep the build's JIT cache out of the tree
        started = time.perf_counter()
        try:
            done = subprocess.run([sys.executable, "-c", _CHILD, HERE, output], env=env,
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                  timeout=BUILD_TIMEOUT)
            log, ok = done.stdout, done.returncode == 0 and os.path.exists(output)
        except (OSError, subprocess.SubprocessError) as exc:
            log, ok = str(exc), False
        finally:
            shutil.rmtree(cache, ignore_errors=True)
        if ok:
            print(log.strip() or f"built {output}", flush=True)
            return None
        if os.path.exists(output):
            os.remove(output)
        tail = "\n".join(log.strip().splitlines()[-25:])
        _warn(f"the ahead-of-time kernel build failed after {time.perf_counter() - started:.1f} s; "
              f"surfcli will work with Numba's JIT instead (slower start-up).\n{tail}")
        return None


setup(
    ext_modules=[Extension(AOT_EXTENSION, sources=[], optional=True)],
    cmdclass={"build_ext": build_ext_with_aot},
)
