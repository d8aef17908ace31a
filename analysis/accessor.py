"""The ``.ballast`` accessor on `xarray.Dataset`, `xarray.DataArray` and `xarray.DataTree`.

On a run (the DataTree of `open_run`, or a Dataset opened with ``engine="ballast"``) it gives
the analysis functions without the first argument:

>>> import analysis
>>> run = analysis.open_run("run.h5")
>>> c = run.ballast.contacts(-1)           # contacts of the last frame (a Dataset)
>>> sorted(c.data_vars)
['bonded', 'i', 'j', 'normal_force', 'point', 'tangential_force']
>>> run.ballast.cycles(wall="sleeper")    # a cyclic-load run  # doctest: +SKIP
>>> int(run["velocity"].ballast.summary(frame=-1).loc["|velocity|", "count"])   # a table
8
"""
from __future__ import annotations

import xarray as xr

from . import breakage, crushing, forcechains, fragments, packing, settlement, stats
from .io import contacts_dataframe, frame_contacts


class _RunAccessor:
    def __init__(self, obj):
        self._obj = obj

    def contacts(self, frame):
        """The contacts of a frame as a Dataset along ``contact``."""
        return frame_contacts(self._obj, frame)

    def contacts_dataframe(self, frames=None):
        return contacts_dataframe(self._obj, frames)

    def settlement(self, wall=None, axis="z"):
        return settlement.settlement(self._obj, wall, axis)

    def cycles(self, **kw):
        return settlement.cycles(self._obj, **kw)

    def final_settlement(self, measure="permanent", **kw):
        return settlement.final_settlement(self._obj, measure, **kw)

    def crushing_metrics(self):
        return crushing.crushing_metrics(self._obj)

    def peak_stress(self):
        return crushing.peak_stress(self._obj)

    def settlement_fit(self, **kw):
        return settlement.settlement_fit(settlement.cycles(self._obj, **kw))

    def axial_strain(self, **kw):
        return packing.axial_strain(self._obj, **kw)

    def volumetric_strain(self, **kw):
        return packing.volumetric_strain(self._obj, **kw)

    def porosity(self, box=None, spacing=None):
        return packing.porosity(self._obj, box, spacing)

    def coordination_number(self, walls=False):
        return packing.coordination_number(self._obj, walls)

    def bond_failures(self):
        return breakage.bond_failures(self._obj)

    def fragment_labels(self, frame=-1):
        return fragments.fragment_labels(self._obj, frame)

    def fragments(self, frame=-1):
        return fragments.fragments(self._obj, frame)

    def breakage_index(self, initial=0, final=-1):
        return fragments.breakage_index(self._obj, initial, final)

    def force_network(self, frame=-1):
        return forcechains.force_network(self._obj, frame)

    def chain_edges(self, frame=-1, **kw):
        return forcechains.chain_edges(self._obj, frame, **kw)

    def summary(self, field, frame=-1):
        return stats.field_statistics(self._obj, field, frame)


@xr.register_dataset_accessor("ballast")
class DatasetAccessor(_RunAccessor):
    """``ds.ballast``: analysis of the run a Dataset was opened from."""


@xr.register_datatree_accessor("ballast")
class DataTreeAccessor(_RunAccessor):
    """``tree.ballast``: analysis of a run opened with `open_run`."""


@xr.register_dataarray_accessor("ballast")
class DataArrayAccessor:
    """``da.ballast``: units and statistics of one field."""

    def __init__(self, obj):
        self._obj = obj

    @property
    def units(self):
        """The ``units`` attribute ("" if none)."""
        return self._obj.attrs.get("units", "")

    def summary(self, frame=None):
        """Statistics table (pandas) of the field, at one frame if it has a frame dim."""
        da = self._obj
        if frame is not None and "frame" in da.dims:
            da = da.isel(frame=frame)
        vec = "xyz" in da.dims
        vals = da.transpose(..., "xyz").values.reshape(-1, 3) if vec else da.values
        return stats.summary_table(vals, name=da.name or "value", units=self.units)

    def magnitude(self):
        """Euclidean norm over ``xyz``, keeping the units."""
        da = self._obj
        out = (da ** 2).sum("xyz") ** 0.5
        out.attrs = {"units": self.units, "long_name": f"|{da.name}|"}
        return out.rename(f"{da.name}_magnitude" if da.name else None)
