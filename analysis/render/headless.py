"""Off-screen OpenGL without a display: pick a working VTK window, probing in a subprocess.

The stock VTK wheel tries X, then EGL, then OSMesa; with no usable GL library the first render
kills the process with a segmentation fault instead of raising. So before this process creates
its first `pyvista.Plotter`, `require_rendering()` renders a tiny image in a child process:
first with EGL (``vtkEGLRenderWindow``: Mesa llvmpipe on a CPU machine, the GPU's driver on
a GPU machine), then with OSMesa. The first that works is put into ``VTK_DEFAULT_OPENGL_WINDOW``
for this process; if none works, `RenderingUnavailable` says what to install.

A window class the user set in ``VTK_DEFAULT_OPENGL_WINDOW`` is probed and kept as is.
``BALLAST_RENDER_PROBE=0`` skips the probe (for a caller that already knows rendering works).

>>> from analysis.render.headless import probe
>>> ok, detail = probe()            # doctest: +SKIP
"""
from __future__ import annotations

import os
import subprocess
import sys

WINDOWS = ("vtkEGLRenderWindow", "vtkOSOpenGLRenderWindow")
INSTALL_HINT = ("install the Mesa EGL libraries, e.g. on Debian/Ubuntu "
                "`apt-get install -y --no-install-recommends libegl1 libgl1-mesa-dri` "
                "(or libosmesa6 for OSMesa)")

_PROBE_CODE = r"""
import os, sys
import pyvista as pv
pv.OFF_SCREEN = True
pv.global_theme.multi_samples = 0
pl = pv.Plotter(off_screen=True, window_size=(32, 24))
pl.set_background("white")
pl.add_mesh(pv.Sphere(radius=1.0), color="red")
img = pl.screenshot(return_img=True)
pl.close()
# a red pixel in the middle and a white corner: the image was really drawn
ok = img.shape == (24, 32, 3) and img[12, 16, 0] > 150 and img[12, 16, 1] < 100 \
    and img[0, 0].min() > 240
print(type(pl.ren_win).__name__ if hasattr(pl, "ren_win") else "", flush=True)
sys.exit(0 if ok else 3)
"""

_result = None


class RenderingUnavailable(RuntimeError):
    """Off-screen rendering does not work here (no usable OpenGL library)."""


def _try(window, timeout):
    env = dict(os.environ)
    env["VTK_DEFAULT_OPENGL_WINDOW"] = window
    env.setdefault("PYVISTA_OFF_SCREEN", "true")
    try:
        p = subprocess.run([sys.executable, "-c", _PROBE_CODE], env=env, capture_output=True,
                           text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return False, f"{window}: the test render took more than {timeout} s"
    if p.returncode == 0:
        return True, window
    if p.returncode < 0 or p.returncode == 139:
        how = f"crashed (signal {-p.returncode if p.returncode < 0 else 11})"
    elif p.returncode == 3:
        how = "rendered a wrong image"
    else:
        how = f"failed (exit status {p.returncode})"
    tail = " | ".join(line for line in (p.stderr or "").strip().splitlines()[-3:] if line)
    return False, f"{window}: the test render {how}" + (f": {tail}" if tail else "")


def probe(timeout=120.0):
    """(ok, detail): can this process render off-screen? Cached after the first call.

    ``detail`` is the working VTK window class, or why none works. Sets
    ``VTK_DEFAULT_OPENGL_WINDOW`` for this process to the class that worked.
    """
    global _result
    if _result is not None:
        return _result
    if os.environ.get("BALLAST_RENDER_PROBE", "1") == "0":
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", WINDOWS[0])
        _result = (True, os.environ["VTK_DEFAULT_OPENGL_WINDOW"] + " (not probed)")
        return _result
    user = os.environ.get("VTK_DEFAULT_OPENGL_WINDOW")
    reasons = []
    for window in ([user] if user else WINDOWS):
        ok, detail = _try(window, timeout)
        if ok:
            os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = window
            _result = (True, window)
            return _result
        reasons.append(detail)
    _result = (False, "; ".join(reasons))
    return _result


def require_rendering():
    """Raise `RenderingUnavailable` (with what to install) unless off-screen rendering works;
    `ballast.runfile.extras.MissingExtraError` (naming the ``[render]`` extra) where its Python
    modules are not installed."""
    from ballast.runfile.extras import require
    for module in ("pyvista", "matplotlib"):
        require("render", module)
    ok, detail = probe()
    if not ok:
        raise RenderingUnavailable(f"off-screen rendering is not available: {detail}. "
                                   f"To fix: {INSTALL_HINT}.")
    return detail


def pyvista():
    """The pyvista module, set up for off-screen rendering (after `require_rendering`)."""
    require_rendering()
    import pyvista as pv
    pv.OFF_SCREEN = True
    # MSAA makes llvmpipe frames 3-4x slower; the impostor spheres are smooth without it
    pv.global_theme.multi_samples = 0
    return pv
