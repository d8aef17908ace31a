"""Output functions for the sweep tests (imported by the Dask workers through the sweep file's
python_path, so they live in a module of their own)."""
import numpy as np
import xarray as xr


def rebound(path, sphere=0):
    """Height [m] of the apex after the first bounce above the contact height (z = radius):
    the highest frame from the first one moving up (later apexes are lower)."""
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        z = ds.position.isel(sphere=sphere).sel(xyz="z").values
        vz = ds.velocity.isel(sphere=sphere).sel(xyz="z").values
        r = float(ds.radius[sphere])
    up = np.flatnonzero(vz > 0)
    if not len(up):
        raise ValueError("the sphere never moves up")
    return float(z[up[0]:].max() - r)


def height(ds, sphere=0):
    """Centre height [m] per frame, a DataArray along ``frame`` (with time and step)."""
    return ds.position.isel(sphere=sphere).sel(xyz="z", drop=True)


def final_kinetic_energy(hist):
    """Kinetic energy [J] at the last history sample (0-d DataArray with units)."""
    return hist.kinetic_energy.isel(sample=-1)


def picky(path, limit=0.0):
    """The rebound, but an error when it is above ``limit`` [m] (a failing output)."""
    h = rebound(path)
    if h > limit:
        raise ValueError(f"rebound {h:.4g} m is above {limit} m")
    return h
