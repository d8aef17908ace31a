"""Output functions of the example sweep (examples/sweep_box_friction.toml).

Each takes a run file's path (or, with ``input = "dataset"``, an xarray Dataset of one group)
and returns a number or an xarray object; `ballast sweep` calls them for every point.
"""
import xarray as xr


def bed_height(path, top_fraction=0.1):
    """Mean height [m] of the top ``top_fraction`` of the stones' tops at the last frame."""
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        last = ds.isel(frame=-1)
        top = (last.position.sel(xyz="z") + last.radius).values
    top.sort()
    k = max(1, int(round(top_fraction * len(top))))
    return xr.DataArray(float(top[-k:].mean()), attrs={"units": "m",
                                                       "long_name": "height of the bed"})


def kinetic_energy(history):
    """Kinetic energy [J] per history sample (with its time, ``kinetic_energy_time`` in the
    results): is the bed at rest?"""
    return history.kinetic_energy
