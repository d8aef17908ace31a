"""Parameter studies on Dask distributed (the command ``ballast sweep SWEEP.toml`` is
`ballast.cli.sweep`).

A sweep file (docs/sweep-format.md) names a base scene, the scene values to vary, the seeds
and the outputs to compute from each run. Every point runs as one Dask task writing its own
run file; finished points are skipped on a rerun; a failed point is reported and the others go
on; the results are gathered into one xarray Dataset (``sweep.nc``) with a summary figure
(``sweep.png``) next to the runs.

>>> from ballast.sweep import read_sweep, run_sweep                # doctest: +SKIP
>>> sw = read_sweep("examples/sweep_box_friction.toml", allow_code=True)  # doctest: +SKIP
>>> result = run_sweep(sw, workers=2)                             # doctest: +SKIP
>>> result.dataset["bed_height"].mean("seed")                      # doctest: +SKIP
"""
from .spec import Output, Parameter, Point, Sweep, latin_hypercube, read_sweep, set_path

__all__ = ["read_sweep", "run_sweep", "gather", "Sweep", "Parameter", "Output", "Point",
           "latin_hypercube", "set_path"]


def __getattr__(name):      # Dask and xarray load only when a sweep runs
    if name == "run_sweep":
        from .runner import run_sweep
        return run_sweep
    if name == "gather":
        from .gather import gather
        return gather
    raise AttributeError(name)
