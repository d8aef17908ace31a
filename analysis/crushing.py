"""Crushing metrics: axial strain and stress of a platen test, peak stress, single-stone
characteristic stress, and the Weibull statistics of stone strengths.

The one definition of each (the solver's crushing tests only drive the platen and record its
force and travel). Strain follows the convention of `analysis.packing`: compression positive,
``eps = u / h0`` with ``u`` the platen's travel towards the specimen counted from the seat and
``h0`` the seated specimen height.

Platen test (run file with the root attribute ``crushing_test``, JSON, written by the
crushing scene: ``platen`` wall name, ``height`` h0 [m] of the seated specimen,
``seat_displacement`` [m] platen travel at the seat, ``area`` [m^2] of the cylinder):

* axial strain per history sample ``eps = (-u_z - seat) / h0`` [1] (samples before the seat
  are negative);
* axial stress ``sigma = F_z / area`` [Pa], F_z the force of the specimen on the platen along
  +z (it pushes the platen up);
* ``peak_stress`` [Pa]: the largest stress at strain >= 0 (after the seat).

Single stone between two platens (McDowell & Amon 2000): characteristic stress
``sigma = F_peak / d^2`` [Pa], d the stone's equivalent diameter. Over a population,
``P_s(sigma) = exp(-(sigma/sigma0)^m)``: `weibull_fit` gives m and the 37 % strength sigma0.

>>> m = crushing_metrics("crush.h5")            # Dataset along time  # doctest: +SKIP
>>> float(peak_stress("crush.h5")) / 1e6        # MPa                    # doctest: +SKIP
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from .io import CRUSHING_TEST, along_time, as_run, group, source_of, stored_test, wall_index


def _test(tree):
    info = stored_test(tree, CRUSHING_TEST)
    if info is None:
        raise ValueError(f"run file '{source_of(tree)}' has no '{CRUSHING_TEST}' attribute: "
                         "it is not a platen crushing test")
    return info


def crushing_metrics(run):
    """Axial strain [1] (compression positive, from the seat), axial stress [Pa] and broken
    bonds [1] per history sample of a platen crushing run, as a Dataset along ``time`` [s]
    (`analysis.io.along_time`: ``sample`` and ``step`` beside it). Attributes: platen, height h0 [m], area [m^2], seat [m]."""
    tree = as_run(run)
    info = _test(tree)
    k = wall_index(tree, info["platen"])
    h = group(tree, "history")
    seat = float(info.get("seat_displacement", 0.0))
    u = -h["wall_displacement"].isel(wall=k, xyz=2).values
    strain = (u - seat) / info["height"]
    stress = h["wall_force"].isel(wall=k, xyz=2).values / info["area"]
    coords = {"time": ("sample", h["time"].values, {"units": "s"})}
    out = xr.Dataset(
        {"strain": ("sample", strain, {"units": "1", "long_name": "axial strain "
                                       "(compression +), platen travel from the seat / h0"}),
         "stress": ("sample", stress, {"units": "Pa", "long_name": "axial stress, platen "
                                       "force / area"}),
         "broken_bonds": ("sample", h["broken_bonds"].values,
                          {"units": "1", "long_name": "bonds broken so far"})},
        coords=coords)
    out.attrs = {"platen": info["platen"], "height": float(info["height"]),
                 "height_units": "m", "area": float(info["area"]), "area_units": "m^2",
                 "seat": seat, "seat_units": "m"}
    return along_time(out, "sample")


def peak_stress(run):
    """The largest axial stress [Pa] after the seat (strain >= 0) of a platen crushing run,
    with the strain [1] at which it occurred in the attribute ``strain``."""
    m = crushing_metrics(run)
    s, e = m["stress"].values, m["strain"].values
    loading = np.flatnonzero(e >= 0)
    if not len(loading):
        raise ValueError("the platen never reached the seat: no loading samples")
    k = loading[int(np.argmax(s[loading]))]
    return xr.DataArray(float(s[k]), attrs={"units": "Pa", "long_name": "peak axial stress",
                                            "strain": float(e[k])})


def peak_force(force):
    """The largest platen force [N] of a force history (array [N])."""
    return float(np.max(np.asarray(force, float)))


def characteristic_stress(force, diameter):
    """Characteristic stress ``F_peak / d^2`` [Pa] of a single-stone test: ``force`` the
    platen force history [N], ``diameter`` d the stone's equivalent diameter [m]."""
    return peak_force(force) / float(diameter) ** 2


def weibull_fit(stress):
    """(m, sigma0) of ``P_s = exp(-(sigma/sigma0)^m)`` fitted by maximum likelihood (scipy;
    location fixed at 0) to the characteristic stresses ``stress`` [Pa]: m [1], sigma0 [Pa]."""
    from scipy.stats import weibull_min
    m, _, s0 = weibull_min.fit(np.asarray(stress, float), floc=0)
    return float(m), float(s0)
