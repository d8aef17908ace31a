"""A reader process for the damaged-run-file tests: reads one run file per request.

Protocol: one JSON object per line on stdin, ``{"reader": NAME, "path": PATH, "out": DIR}``;
one JSON object per line on stdout, ``{"outcome": "clean" | "traceback" | "accepted", ...}``.
A reader that hangs or crashes this process is seen by the parent (`runfile_cases.Readers`)
as no answer within its timeout, or as the process gone: the parent then starts a new one.

The readers are the public functions behind each way of reading a run (``ballast info`` is
`ballast.runfile.describe`, ``ballast run --restart`` is `Simulation.restart` after the
stored scene's ``[run]`` table, as in ``ballast/cli/run.py``, then 10 steps), so the
outcome is judged by the exception class: `RunFileError` / `InputError` are clean, anything else is a traceback.
"""
import hashlib
import json
import os
import re
import sys
import traceback

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402


def sha(a):
    return hashlib.sha1(np.ascontiguousarray(a).tobytes()).hexdigest()[:16]


def frames_summary(ds):
    n = int(ds.sizes.get("frame", 0))
    pos = ds["position"].values
    t = ds["time"].values
    return {"n": n, "steps": [int(s) for s in ds["step"].values],
            "time_ok": bool(np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)),
            "pos": [sha(pos[k]) for k in range(n)]}


def read_info(path, out):
    from ballast.runfile import describe
    text = describe(path)
    m = re.search(r"frames: (\d+)", text)
    return {"n": int(m.group(1)) if m else -1}


def read_open_run(path, out):
    import analysis
    tree = analysis.open_run(path)
    try:
        tree = tree.load()
        return frames_summary(tree.to_dataset(inherit=False))
    finally:
        tree.close()


def read_dataset(path, out):
    import xarray as xr
    ds = xr.open_dataset(path, engine="ballast")
    try:
        res = frames_summary(ds.load())
    finally:
        ds.close()
    h = xr.open_dataset(path, engine="ballast", group="history")
    try:
        h.load()
    finally:
        h.close()
    return res


def read_datatree(path, out):
    import xarray as xr
    tree = xr.open_datatree(path, engine="ballast")
    try:
        tree = tree.load()
        return frames_summary(tree.to_dataset(inherit=False))
    finally:
        tree.close()


def read_restart(path, out):
    import ballast
    from ballast.runfile import read_scene_text
    from ballast.runsettings import simulation_kwargs
    from ballast.scene import Scene
    rs = Scene.from_toml_string(read_scene_text(path), source=f"{path}:scene").run_settings
    kw = simulation_kwargs(rs, overrides={"threads": 1}, exclude=("dt", "force_dt", "seed"))
    sim = ballast.Simulation.restart(path, progress=False, **kw)
    step, x = int(sim.step), sim.spheres.position.copy()
    sim.run(steps=10)          # (no new run file: creating one is the writer's, tested apart)
    ok = bool(np.all(np.isfinite(sim.spheres.position)))
    return {"step": step, "x": sha(x), "finite": ok}


READERS = {"info": read_info, "open_run": read_open_run, "dataset": read_dataset,
           "datatree": read_datatree, "restart": read_restart}


def main():
    import ballast  # noqa: F401  (imported before the first request, so that a request's
    import analysis  # noqa: F401  time is the reader's own: the "within a second" checks)
    import xarray  # noqa: F401
    from ballast.errors import InputError
    from ballast.runfile import RunFileError
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        req = json.loads(line)
        try:
            res = READERS[req["reader"]](req["path"], req.get("out", "."))
            ans = {"outcome": "accepted", **res}
        except (RunFileError, InputError) as exc:
            ans = {"outcome": "clean", "error": type(exc).__name__, "message": str(exc)}
        except Exception as exc:          # noqa: BLE001 - what the tests count
            ans = {"outcome": "traceback", "error": type(exc).__name__,
                   "message": str(exc)[:500], "where": traceback.format_exc()[-800:]}
        print(json.dumps(ans), flush=True)


if __name__ == "__main__":
    main()
