"""The ``.ballast`` accessor on `xarray.Dataset`, `xarray.DataArray` and `xarray.DataTree`.

On a run (the DataTree of `open_run`, or a Dataset opened with ``engine="ballast"``) it gives
the analysis functions without the first argument. Their results per frame or per history
sample are along ``time`` [s] (the index; ``frame`` or ``sample`` and ``step`` are coordinates
beside it, `analysis.io.along_time`), so ``.plot()`` draws them against time [s],
``.sel(time=t, method="nearest")`` picks by time, ``.sel(frame=k)`` by frame number and
``.isel(time=-1)`` the last:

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

from collections.abc import Sequence
from typing import TYPE_CHECKING

import xarray as xr

from . import breakage, crushing, forcechains, fragments, packing, settlement, stats, triaxial
from .io import contacts_dataframe, frame_contacts

if TYPE_CHECKING:
    import networkx as nx
    import pandas as pd
    import pyvista as pv


class _RunAccessor:
    """The analysis functions of `analysis` on the run behind this object (``self._obj``:
    a DataTree of `analysis.open_run` or a Dataset opened from a run file)."""

    #: the public methods, for ``dir()`` and tab completion
    _METHODS = ("contacts", "contacts_dataframe", "settlement", "cycles", "final_settlement",
                "settlement_fit", "crushing_metrics", "peak_stress", "axial_strain",
                "volumetric_strain", "porosity", "coordination_number", "bond_failures",
                "fragment_labels", "fragments", "breakage_index", "force_network",
                "chain_edges", "summary", "triaxial_cycles", "permanent_axial_strain",
                "triaxial_axial_strain", "triaxial_volumetric_strain", "lateral_stress",
                "lateral_stress_error", "to_pyvista")

    def __init__(self, obj: xr.Dataset | xr.DataTree) -> None:
        self._obj = obj

    def __dir__(self) -> list[str]:
        return sorted(set(object.__dir__(self)) | set(self._METHODS))

    def contacts(self, frame: int) -> xr.Dataset:
        """The contacts of one frame (`analysis.io.frame_contacts`).

        Parameters
        ----------
        frame : int
            Frame index (negative counts from the end).

        Returns
        -------
        xarray.Dataset
            Along ``contact``: ``i``, ``j`` (sphere, or wall ``-(j + 1)``), ``point`` [m],
            ``normal_force`` and ``tangential_force`` [N] on sphere ``i``, ``bonded``.

        Examples
        --------
        >>> import analysis
        >>> analysis.open_run("run.h5").ballast.contacts(-1).sizes["xyz"]
        3
        """
        return frame_contacts(self._obj, frame)

    def contacts_dataframe(self, frames: int | Sequence[int] | None = None) -> pd.DataFrame:
        """Contacts of the given frames (default all) as a `pandas.DataFrame`, one row per
        contact (`analysis.io.contacts_dataframe`): positions [m], forces [N].

        Parameters
        ----------
        frames : int or sequence of int, optional
            Frame indices; None: every frame.

        Examples
        --------
        >>> import analysis
        >>> df = analysis.open_run("run.h5").ballast.contacts_dataframe(-1)
        >>> list(df.columns[:5])
        ['frame', 'time', 'step', 'i', 'j']
        """
        return contacts_dataframe(self._obj, frames)

    def settlement(self, wall: str | int | None = None, axis: str = "z") -> xr.DataArray:
        """Settlement [m] of a wall vs time, one value per history sample
        (`analysis.settlement.settlement`).

        Parameters
        ----------
        wall : str or int, optional
            Wall name or index; default `analysis.settlement.default_wall`.
        axis : {"x", "y", "z"}
            The settlement is the displacement along ``-axis``.

        Returns
        -------
        xarray.DataArray
            Along ``time`` [s] (``sample`` and ``step`` beside it); zero at the end of
            seating (attr ``zero``).

        Examples
        --------
        >>> import analysis
        >>> analysis.open_run("run.h5").ballast.settlement("floor").attrs["units"]
        'm'
        """
        return settlement.settlement(self._obj, wall, axis)

    def cycles(self, wall: str | int | None = None, axis: str = "z",
               frequency: float | None = None, start: float | None = None,
               area: float | None = None, depth: float | None = None) -> xr.Dataset:
        """Per-cycle settlement and elasticity of a cyclically loaded wall
        (`analysis.settlement.cycles`).

        Parameters
        ----------
        wall : str or int, optional
            The loaded wall; default from the run's ``cyclic_test``.
        axis : {"x", "y", "z"}
            Loading axis.
        frequency : float, optional
            Load frequency [Hz]; default from the test, the scene or the load.
        start : float, optional
            Start of the first cycle window [s]; default the end of seating t0.
        area : float, optional
            Loaded area [m^2] for the modulus; default the wall's footprint.
        depth : float, optional
            Bed depth [m] for the modulus; default the bed height at the first frame.

        Returns
        -------
        xarray.Dataset
            Along ``cycle`` (coordinate N = 1, 2, ...): ``permanent``, ``resilient`` [m],
            ``stiffness`` [N/m], ``modulus`` [Pa], ``complete``, ...

        Examples
        --------
        >>> c = run.ballast.cycles(wall="sleeper")      # a cyclic run  # doctest: +SKIP
        >>> c["permanent"].sel(cycle=10)                                  # doctest: +SKIP
        """
        return settlement.cycles(self._obj, wall, axis, frequency, start, area, depth)

    def final_settlement(self, measure: str = "permanent", wall: str | int | None = None,
                         axis: str = "z", frequency: float | None = None,
                         start: float | None = None) -> xr.DataArray:
        """The settlement [m] after the last complete cycle
        (`analysis.settlement.final_settlement`).

        Parameters
        ----------
        measure : {"permanent", "settlement_total", "settlement_stones"}
            Which settlement (see `cycles`).
        wall, axis, frequency, start
            As in `cycles` (frequency [Hz], start [s]).

        Examples
        --------
        >>> float(run.ballast.final_settlement())          # [m]  # doctest: +SKIP
        """
        return settlement.final_settlement(self._obj, measure, wall=wall, axis=axis,
                                           frequency=frequency, start=start)

    def settlement_fit(self, wall: str | int | None = None, n_min: int = 1) -> xr.Dataset:
        """Least-squares fit ``S = a + b ln N`` of the permanent settlement per cycle
        (`analysis.settlement.settlement_fit`): ``a`` [m], ``b`` [m], ``n`` [1].

        Parameters
        ----------
        wall : str or int, optional
            The loaded wall (see `cycles`).
        n_min : int
            First cycle N fitted.

        Examples
        --------
        >>> float(run.ballast.settlement_fit("sleeper")["b"])    # [m]  # doctest: +SKIP
        """
        return settlement.settlement_fit(settlement.cycles(self._obj, wall), n_min)

    def triaxial_cycles(self) -> xr.Dataset:
        """Per load cycle of a cyclic triaxial run (`analysis.triaxial.cycles`): permanent
        axial and volumetric strain [1], resilient axial strain [1], resilient modulus [Pa],
        deviator amplitude [Pa], tracking error [1], complete.

        Examples
        --------
        >>> run.ballast.triaxial_cycles()["resilient_modulus"]     # doctest: +SKIP
        """
        return triaxial.cycles(self._obj)

    def permanent_axial_strain(self, cycle: int | None = None) -> xr.DataArray:
        """Permanent axial strain [1] after load cycle ``cycle`` (all cycles if None) of a
        cyclic triaxial run (`analysis.triaxial.permanent_axial_strain`), zero at the end of
        consolidation, compression positive.

        Parameters
        ----------
        cycle : int, optional
            Load cycle N (1, 2, ...).

        Examples
        --------
        >>> float(run.ballast.permanent_axial_strain(10))          # doctest: +SKIP
        """
        return triaxial.permanent_axial_strain(self._obj, cycle)

    def triaxial_axial_strain(self) -> xr.DataArray:
        """Axial strain [1] per history sample of a cyclic triaxial run, from the platens
        (`analysis.triaxial.axial_strain`).

        Examples
        --------
        >>> run.ballast.triaxial_axial_strain().attrs["zero"]        # doctest: +SKIP
        'end of consolidation'
        """
        return triaxial.axial_strain(self._obj)

    def triaxial_volumetric_strain(self) -> xr.DataArray:
        """Volumetric strain [1] per frame of a cyclic triaxial run, from the envelope of the
        outermost spheres (`analysis.triaxial.volumetric_strain`).

        Examples
        --------
        >>> run.ballast.triaxial_volumetric_strain().dims            # doctest: +SKIP
        ('time',)
        """
        return triaxial.volumetric_strain(self._obj)

    def lateral_stress(self) -> xr.DataArray:
        """Lateral stress [Pa] the specimen carries at the membrane, per frame and height
        band, of a cyclic triaxial run (`analysis.triaxial.lateral_stress`).

        Examples
        --------
        >>> run.ballast.lateral_stress().dims                        # doctest: +SKIP
        ('time', 'band')
        """
        return triaxial.lateral_stress(self._obj)

    def lateral_stress_error(self, start: float | None = None,
                             end: float | None = None) -> xr.DataArray:
        """Per height band, the mean lateral stress over ``start``..``end`` [s] (default: the
        second half of the consolidation) over sigma3', minus 1 [1]
        (`analysis.triaxial.lateral_stress_error`).

        Parameters
        ----------
        start, end : float, optional
            The time window [s].

        Examples
        --------
        >>> abs(run.ballast.lateral_stress_error()).max()            # doctest: +SKIP
        """
        return triaxial.lateral_stress_error(self._obj, start, end)

    def crushing_metrics(self) -> xr.Dataset:
        """Axial strain [1], stress [Pa] and broken bonds [1] per history sample (along
        ``time`` [s]) of a platen crushing run (`analysis.crushing.crushing_metrics`).

        Examples
        --------
        >>> run.ballast.crushing_metrics()["stress"].max()     # a crushing run  # doctest: +SKIP
        """
        return crushing.crushing_metrics(self._obj)

    def peak_stress(self) -> xr.DataArray:
        """The largest axial stress [Pa] of a platen crushing run, with its strain [1] in the
        attribute ``strain`` (`analysis.crushing.peak_stress`).

        Examples
        --------
        >>> float(run.ballast.peak_stress())     # a crushing run  # doctest: +SKIP
        """
        return crushing.peak_stress(self._obj)

    def axial_strain(self, axis: str = "z", top: float | None = None,
                     bottom: float | None = None, reference: int = 0) -> xr.DataArray:
        """Axial strain [1] per frame (along ``time`` [s]), compression positive
        (`analysis.packing.axial_strain`).

        Parameters
        ----------
        axis : {"x", "y", "z"}
            Axis of the height.
        top, bottom : float, optional
            Fixed top and bottom [m] of the specimen; default the sphere extents.
        reference : int
            Frame of zero strain.

        Examples
        --------
        >>> import analysis
        >>> abs(float(analysis.open_run("run.h5").ballast.axial_strain()[0]))
        0.0
        """
        return packing.axial_strain(self._obj, axis, top, bottom, reference)

    def volumetric_strain(self, reference: int = 0) -> xr.DataArray:
        """Volumetric strain [1] per frame (along ``time`` [s]), compression positive
        (`analysis.packing.volumetric_strain`).

        Parameters
        ----------
        reference : int
            Frame of zero strain.

        Examples
        --------
        >>> import analysis
        >>> abs(float(analysis.open_run("run.h5").ballast.volumetric_strain()[0]))
        0.0
        """
        return packing.volumetric_strain(self._obj, reference)

    def porosity(self, box: Sequence[Sequence[float]] | None = None,
                 spacing: float | None = None) -> xr.DataArray:
        """Porosity [1] per frame (along ``time`` [s]) in a box (`analysis.packing.porosity`).

        Parameters
        ----------
        box : ((xmin, ymin, zmin), (xmax, ymax, zmax)), optional
            The box [m]; default the sphere extents at each frame.
        spacing : float, optional
            Grid spacing [m] of the union volume.

        Examples
        --------
        >>> import analysis
        >>> analysis.open_run("run.h5").ballast.porosity().attrs["units"]
        '1'
        """
        return packing.porosity(self._obj, box, spacing)

    def coordination_number(self, walls: bool = False) -> xr.DataArray:
        """Mean coordination number Z [1] per frame (along ``time`` [s])
        (`analysis.packing.coordination_number`).

        Parameters
        ----------
        walls : bool
            Count the contacts with walls too.

        Examples
        --------
        >>> import analysis
        >>> analysis.open_run("run.h5").ballast.coordination_number().dims
        ('time',)
        """
        return packing.coordination_number(self._obj, walls)

    def bond_failures(self, times: Sequence[float] | None = None) -> xr.Dataset:
        """Cumulative broken bonds [1] vs time (`analysis.breakage.bond_failures`):
        ``total``, ``tension``, ``shear`` and ``fraction``.

        Parameters
        ----------
        times : sequence of float, optional
            Where to count [s]; default the history sample times.

        Examples
        --------
        >>> import analysis
        >>> bf = analysis.open_run("run.h5").ballast.bond_failures()
        >>> int(bf["total"][0]), bf.attrs["n_bonds"]        # none broken before the drop
        (0, 2)
        """
        return breakage.bond_failures(self._obj, times)

    def fragment_labels(self, frame: int = -1) -> xr.DataArray:
        """Fragment label (0..F-1) of each sphere at a frame
        (`analysis.fragments.fragment_labels`).

        Parameters
        ----------
        frame : int
            Frame index (negative counts from the end).

        Examples
        --------
        >>> import analysis
        >>> analysis.open_run("run.h5").ballast.fragment_labels(0).values.tolist()
        [0, 1, 2, 3, 4, 5, 5, 5]
        """
        return fragments.fragment_labels(self._obj, frame)

    def fragments(self, frame: int = -1) -> xr.Dataset:
        """Table of the fragments at a frame (`analysis.fragments.fragments`):
        ``n_spheres`` [1], ``volume`` [m^3], ``mass`` [kg], ``size`` [m], ...

        Parameters
        ----------
        frame : int
            Frame index (negative counts from the end).

        Examples
        --------
        >>> import analysis
        >>> analysis.open_run("run.h5").ballast.fragments(0).sizes["fragment"]  # 5 + stone
        6
        """
        return fragments.fragments(self._obj, frame)

    def breakage_index(self, initial: int = 0, final: int = -1) -> xr.Dataset:
        """Ballast breakage index BBI [1] between two frames
        (`analysis.fragments.breakage_index`).

        Parameters
        ----------
        initial, final : int
            The two frames.

        Examples
        --------
        >>> run.ballast.breakage_index()["BBI"]          # a crushing run  # doctest: +SKIP
        """
        return fragments.breakage_index(self._obj, initial, final)

    def force_network(self, frame: int = -1) -> nx.Graph:
        """The force network of a frame as a `networkx.Graph`, contact forces [N] on the
        edges (`analysis.forcechains.force_network`).

        Parameters
        ----------
        frame : int
            Frame index (negative counts from the end).

        Examples
        --------
        >>> import analysis
        >>> g = analysis.open_run("run.h5").ballast.force_network(-1)
        >>> g.number_of_nodes() >= 8
        True
        """
        return forcechains.force_network(self._obj, frame)

    def chain_edges(self, frame: int = -1, angle: float = 45.0,
                    min_length: int = 3) -> xr.Dataset:
        """The links of the force chains of a frame (`analysis.forcechains.chain_edges`):
        ``i``, ``j``, ``force`` [N], ``chain``.

        Parameters
        ----------
        frame : int
            Frame index (negative counts from the end).
        angle : float
            Largest angle [deg] between successive links of a chain.
        min_length : int
            Fewest spheres in a chain.

        Examples
        --------
        >>> import analysis
        >>> sorted(analysis.open_run("run.h5").ballast.chain_edges(-1).data_vars)
        ['chain', 'force', 'i', 'j']
        """
        return forcechains.chain_edges(self._obj, frame, angle, min_length)

    def summary(self, field: str, frame: int = -1) -> pd.DataFrame:
        """Statistics table of one field at one frame (`analysis.stats.field_statistics`),
        in the field's units.

        Parameters
        ----------
        field : str
            A frame variable (``"velocity"``, ``"radius"``, ...) or ``"fn"`` (contact normal
            force [N]).
        frame : int
            Frame index (negative counts from the end).

        Examples
        --------
        >>> import analysis
        >>> int(analysis.open_run("run.h5").ballast.summary("radius").loc["radius", "count"])
        8
        """
        return stats.field_statistics(self._obj, field, frame)

    def to_pyvista(self, frame: int = -1, displacement_from: int = 0) -> pv.MultiBlock:
        """One frame as a `pyvista.MultiBlock` (`analysis.vtk.to_pyvista`): blocks
        ``spheres`` (points with ``radius``, ``diameter`` [m], ``speed`` [m/s],
        ``displacement`` [m] since frame ``displacement_from`` ...), ``walls`` and
        ``contacts`` (lines with ``normal_force`` [N]).

        Parameters
        ----------
        frame : int
            Frame index (negative counts from the end).
        displacement_from : int
            Reference frame of the ``displacement`` arrays.

        Examples
        --------
        >>> import analysis
        >>> mb = analysis.open_run("run.h5").ballast.to_pyvista(-1)
        >>> mb.keys(), mb["spheres"].n_points
        (['spheres', 'walls', 'contacts'], 8)
        """
        from .vtk import to_pyvista
        return to_pyvista(self._obj, frame, displacement_from)


@xr.register_dataset_accessor("ballast")
class DatasetAccessor(_RunAccessor):
    """``ds.ballast``: analysis of the run a Dataset was opened from."""


@xr.register_datatree_accessor("ballast")
class DataTreeAccessor(_RunAccessor):
    """``tree.ballast``: analysis of a run opened with `open_run`."""


@xr.register_dataarray_accessor("ballast")
class DataArrayAccessor:
    """``da.ballast``: units and statistics of one field."""

    _METHODS = ("units", "summary", "magnitude")

    def __init__(self, obj: xr.DataArray) -> None:
        self._obj = obj

    def __dir__(self) -> list[str]:
        return sorted(set(object.__dir__(self)) | set(self._METHODS))

    @property
    def units(self) -> str:
        """The ``units`` attribute ("" if none).

        Examples
        --------
        >>> import analysis
        >>> analysis.open_run("run.h5")["velocity"].ballast.units
        'm/s'
        """
        return self._obj.attrs.get("units", "")

    def summary(self, frame: int | None = None) -> pd.DataFrame:
        """Statistics table (`pandas.DataFrame`, in the field's units) of the field, at one
        frame if it has a ``frame`` dimension; a vector field (``xyz``) gets a row per
        component and one for its magnitude.

        Parameters
        ----------
        frame : int, optional
            Frame index (negative counts from the end); None: all frames together.

        Examples
        --------
        >>> import analysis
        >>> t = analysis.open_run("run.h5")["velocity"].ballast.summary(frame=-1)
        >>> t.loc["|velocity|", "units"]
        'm/s'
        """
        da = self._obj
        if frame is not None and "frame" in da.dims:
            da = da.isel(frame=frame)
        vec = "xyz" in da.dims
        vals = da.transpose(..., "xyz").values.reshape(-1, 3) if vec else da.values
        return stats.summary_table(vals, name=da.name or "value", units=self.units)

    def magnitude(self) -> xr.DataArray:
        """Euclidean norm over ``xyz``, in the field's units.

        Examples
        --------
        >>> import analysis
        >>> analysis.open_run("run.h5")["velocity"].ballast.magnitude().dims
        ('frame', 'sphere')
        """
        da = self._obj
        out = (da ** 2).sum("xyz") ** 0.5
        out.attrs = {"units": self.units, "long_name": f"|{da.name}|"}
        return out.rename(f"{da.name}_magnitude" if da.name else None)
