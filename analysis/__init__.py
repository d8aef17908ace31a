"""BallastDEM analysis: the xarray view of run files and the numbers and figures of a study.

Reads run files (schema ``ballastdem-run``, ``docs/run-file.md``) by their schema with h5py,
h5netcdf and xarray and never imports the solver, so it works on a run written by another
process, a run still being written (SWMR) and a run left by a crashed writer.

Opening (`analysis.io`)
    `open_run(path)` -> `xarray.DataTree` (root: frames; ``contacts``, ``history``,
    ``events``), lazy; ``xr.open_dataset(path, engine="ballast", group=...)`` and
    ``xr.open_datatree(path, engine="ballast")`` (backend in `analysis.backend`);
    coordinates ``wall`` (names), ``xyz``, and ``time`` [s] indexed along ``frame`` and
    ``sample`` (`analysis.io.open_group` says where; the tree's ``history`` node is along
    ``time``, so ``run["history"].sel(time=t)`` works); the ``.ballast`` accessor on Dataset,
    DataArray and DataTree (`analysis.accessor`); `frame_contacts(run, k)`,
    `contacts_dataframe(run, frames)`.
Computations (xarray objects with ``units`` attributes)
    `analysis.settlement`: settlement vs time (zero at the end of seating), `cycles`
    (permanent / resilient displacement, stiffness and resilient modulus per cycle, complete
    flag, seating, tracking error), `settlement_fit` (S = a + b ln N), `final_settlement`;
    `analysis.packing`: axial and volumetric strain (compression positive), porosity (union
    volume of the spheres), coordination number;
    `analysis.crushing`: platen test strain, stress and peak stress, single-stone
    characteristic stress F/d^2, Weibull fit of stone strengths;
    `analysis.breakage`: bond failures over time, by mode, per agglomerate, against strain;
    `analysis.fragments`: fragments, size distributions, ballast breakage index;
    `analysis.forcechains`: force networks (networkx) and chains (Peters et al. 2005);
    `analysis.stats`: summary tables (pandas), contact-force statistics;
    `analysis.displacement`: sphere displacement since a reference frame.
Figures, report, exports
    `analysis.figures` (each returns a matplotlib Figure), `report(run, "report.pdf")`
    (also ``ballast report run.h5 -o report.pdf``), `analysis.export` (Parquet, GraphML, VTU);
    `analysis.vtk`: ParaView series (spheres, walls, contacts) and `to_pyvista(run, frame)`
    (also ``run.ballast.to_pyvista(frame)``), a pyvista MultiBlock for notebooks;
    `analysis.walls`: the walls' geometry as drawn and exported.

Stable names for other packages (the off-screen renderer in ``analysis.render``):

- ``analysis.fragments.fragment_labels(run, frame)`` -> DataArray (sphere,) of fragment ids
  0..F-1 ("distinct blocks"), numbered by each fragment's lowest sphere index;
- ``analysis.forcechains.chain_edges(run, frame, angle=45.0, min_length=3)`` -> Dataset
  along ``edge``: ``i``, ``j`` (spheres), ``force`` [N], ``chain``;
- their array cores, which the renderer calls on the arrays it reads per frame:
  ``analysis.fragments.fragment_roots(n, pairs, body_of)`` (lowest sphere index of each
  sphere's fragment) and ``analysis.forcechains.strong_contacts(contacts, threshold)`` (the
  sphere-sphere contacts above a normal-force threshold [N], default the mean);
- ``analysis.forcechains.force_network(run, frame)`` -> networkx.Graph of all contacts,
  ``analysis.forcechains.chain_network(run, frame)`` -> networkx.Graph of the chains;
- ``analysis.open_run(path)``, ``analysis.frame_contacts(run, frame)``.

``run`` is everywhere a path, the DataTree of `open_run`, or a Dataset opened from a run file.

The examples in the modules' docstrings read a run file ``run.h5``; the numbers they show are
those of the one tests/test_doctests.py writes (8 spheres: a row of five on the floor and a
stone of three bonded spheres dropped onto it, whose two bonds break; 11 frames).

>>> import analysis
>>> run = analysis.open_run("run.h5")                                   # doctest: +SKIP
>>> c = analysis.settlement.cycles(run, wall="sleeper")                  # doctest: +SKIP
>>> analysis.settlement.settlement_fit(c)["b"]                            # doctest: +SKIP
>>> analysis.report(run, "report.pdf")                                  # doctest: +SKIP
"""
import importlib

_SUBMODULES = ("accessor", "backend", "breakage", "crushing", "displacement", "export",
               "figures", "forcechains",
               "fragments", "h5view", "io", "packing", "render", "reporting", "settlement",
               "stats", "vtk", "walls")
_FROM_IO = ("RunFileError", "contacts_dataframe", "frame_contacts", "open_group", "open_run")
__all__ = list(_SUBMODULES) + list(_FROM_IO) + ["report", "__version__"]


def _version():
    # the installed distribution's version; a source tree that was never installed has none
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("ballastdem")
    except PackageNotFoundError:
        return "0+unknown"


#: the version of the ``ballastdem`` distribution this package belongs to
__version__ = _version()


def __dir__():
    # the lazily loaded names (submodules, open_run, report) are listed before first use,
    # so dir() and tab completion show them
    return sorted(set(globals()) | set(__all__))


def __getattr__(name):
    # submodules load on first use, so that `ballast` (whose CLI registers `ballast report`
    # from analysis.cli) starts without importing xarray and matplotlib
    if name in _FROM_IO:
        value = getattr(importlib.import_module(".io", __name__), name)
    elif name == "report":
        value = importlib.import_module(".reporting", __name__).report
    elif name in _SUBMODULES:
        value = importlib.import_module("." + name, __name__)
    else:
        raise AttributeError(f"module 'analysis' has no attribute {name!r}")
    globals()[name] = value
    return value
