"""How do Numba's cache=True and parallel=True behave together, and what does start-up cost?

    python benchmarks/bench_jit.py

Each measurement runs in a fresh Python process with its own empty (or
warm) NUMBA_CACHE_DIR, timing one kernel of the same loop (a 4x4 transform of
2M points) compiled four ways:

* nogil=True, cache=True  — surfcli's policy (a thread pool does the parallel work);
* parallel=True (prange), cache=True;
* and each of them again with the cache warm.

It then times surfcli's own start-up: all kernels compiled cold, loaded from a
warm cache, and the ahead-of-time extension (when built), each as the time
to the first rendered frame of a tiny plot in a fresh process.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import textwrap

KERNEL = """
import time, numpy as np
t0 = time.perf_counter()
import numba
t1 = time.perf_counter()
@numba.njit(cache=True, {opts})
def transform(p, m, out):
    for v in {rng}(p.shape[0]):
        for r in range(4):
            out[v, r] = m[r, 0] * p[v, 0] + m[r, 1] * p[v, 1] + m[r, 2] * p[v, 2] + m[r, 3]
p = np.random.rand(2_000_000, 3); m = np.eye(4); out = np.empty((len(p), 4))
t2 = time.perf_counter(); transform(p, m, out); t3 = time.perf_counter()
transform(p, m, out); t4 = time.perf_counter()
print(f"{{t1 - t0:.3f}} {{t3 - t2:.3f}} {{t4 - t3:.4f}}")
"""

STARTUP = """
import time
t0 = time.perf_counter()
import surfcli
f = surfcli.plot("sin(x)*cos(y)", grid=(20, 20), size=(64, 48), aa=1)
print(f"{time.perf_counter() - t0:.3f} {f.timings.get('compile', f.timings.get('jit-load', 0.0)):.3f}")
"""


def run(code, env):
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, capture_output=True,
                          text=True, timeout=600)
    if done.returncode != 0:
        return None, done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "failed"
    return done.stdout.split(), None


def main():
    print("== one kernel, fresh process each (import numba | first call | second call) ==")
    for label, opts, rng in (("nogil=True, cache=True (surfcli)", "nogil=True", "range"),
                             ("parallel=True, cache=True", "parallel=True", "numba.prange")):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            code = KERNEL.format(opts=opts, rng=rng)
            # the cache is keyed to the source file: keep one file for both runs
            path = os.path.join(cache, "kernel.py")
            with open(path, "w") as f:
                f.write(textwrap.dedent(code))
            for state in ("cold cache", "warm cache"):
                done = subprocess.run([sys.executable, path], env=env, capture_output=True, text=True,
                                      timeout=600)
                if done.returncode != 0:
                    print(f"  {label:36s} {state}: failed: {done.stderr.strip().splitlines()[-1]}")
                    continue
                imp, first, second = (float(x) for x in done.stdout.split())
                print(f"  {label:36s} {state}: import {imp:.3f} s, first call {first:.3f} s "
                      f"(compile or load + run), second call {second * 1e3:.1f} ms", flush=True)

    print("== surfcli start-up: fresh process, tiny plot (seconds to the first frame | JIT part) ==")
    with tempfile.TemporaryDirectory() as cache:
        jit = dict(os.environ, SURFCLI_JIT="1", NUMBA_CACHE_DIR=cache)
        for state in ("JIT, cold cache", "JIT, warm cache"):
            out, err = run(STARTUP, jit)
            print(f"  {state:24s} " + (f"{out[0]} s (compile/load {out[1]} s)" if out else f"failed: {err}"),
                  flush=True)
    aot = {k: v for k, v in os.environ.items() if k != "SURFCLI_JIT"}
    out, err = run("import surfcli.kernels.registry as r; print(r.get().kind, 0)", aot)
    if out and out[0] == "aot":
        out, err = run(STARTUP, aot)
        print(f"  {'ahead-of-time extension':24s} " + (f"{out[0]} s" if out else f"failed: {err}"))
    else:
        print("  ahead-of-time extension  not built here (pip install . builds it)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
