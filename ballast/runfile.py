"""The run file: schema ``ballastdem-run`` version 1, and the functions that read it.

A run file is HDF5 laid out as netCDF4 (dimension scales), written by `ballast.RunWriter` in
SWMR mode (single writer, multiple readers), so it can be read while it is being written and
after the writer was killed. The written specification is ``docs/run-file.md``; the tables
below are its machine-readable form, and the writer creates the file from them.

Reading
-------
Always open with ``swmr=True``: it works on a closed file, on a file that is being written, and
on a file left by a crashed writer (whose "open for write" flag stays set, so a plain open
fails). The helpers here do that, and they drop a frame (or history sample) whose ``time`` is
still NaN, i.e. one that the writer had begun but not finished.

>>> from ballast import runfile
>>> ds = runfile.open_frames("run.h5")                     # doctest: +SKIP
>>> ds.position.isel(frame=-1)                             # doctest: +SKIP
>>> print(runfile.describe("run.h5"))                      # doctest: +SKIP
>>> state = runfile.read_checkpoint("run.h5")              # doctest: +SKIP
"""
from __future__ import annotations

import os
import socket
import time as _time
from dataclasses import dataclass

import numpy as np

from .errors import BallastError

SCHEMA = "ballastdem-run"
SCHEMA_VERSION = 1

#: keyword arguments for ``h5py.File`` (and xarray's ``driver_kwds``) that every reader uses
READ_KWARGS = {"swmr": True, "libver": "latest"}
#: the format the writer creates: v110 supports SWMR and is read by HDF5 1.10 tools
#: (``"latest"`` would mean the HDF5 2.0 format with the bundled library)
WRITE_LIBVER = ("v110", "v110")


class RunFileError(BallastError, OSError):
    """A run file that cannot be created, opened or read as schema ``ballastdem-run``."""


# ------------------------------------------------------------------------------------ schema
@dataclass(frozen=True)
class Variable:
    """One variable of the schema: name, dimension names, dtype, units, meaning.

    ``dtype`` is a numpy dtype string, or ``"str"`` for a variable-length UTF-8 string.
    ``fill`` is the HDF5 fill value (None: HDF5's default, zero); ``time`` uses NaN so that
    an unfinished frame is recognisable.
    """

    name: str
    dims: tuple
    dtype: str
    units: str
    long_name: str
    fill: float | None = None


#: dimensions per group: a size, None for unlimited, or the name of what sets the size
DIMENSIONS = {
    "/": {"frame": None, "sphere": "number of spheres", "body": "number of rigid bodies "
          "(clumps)", "bond": "number of bonds", "wall": "number of walls", "xyz": 3, "quat": 4},
    "contacts": {"contact": None},
    "history": {"sample": None},
    "events": {"event": None},
    "templates": {"template": "number of clump templates", "member": "members of all templates"},
    "checkpoint": {},
    "checkpoint/slot0": {"ckpt_<name>": None},
    "checkpoint/slot1": {"ckpt_<name>": None},
}

_F = ("frame",)
ROOT_VARIABLES = (
    Variable("xyz", ("xyz",), "str", "1", "Cartesian component (x, y, z)"),
    Variable("quat", ("quat",), "str", "1", "quaternion component (w, x, y, z)"),
    Variable("radius", ("sphere",), "f8", "m", "sphere radius"),
    Variable("material_of", ("sphere",), "i4", "1",
             "material index of the sphere (order of the scene's materials)"),
    Variable("body_of", ("sphere",), "i8", "1", "rigid body (clump) of the sphere, -1 if free"),
    Variable("agglomerate_of", ("sphere",), "i8", "1",
             "bonded agglomerate of the sphere, -1 if none"),
    Variable("wall_name", ("wall",), "str", "1", "wall name"),
    Variable("bond_i", ("bond",), "i8", "1", "first sphere of the bond"),
    Variable("bond_j", ("bond",), "i8", "1", "second sphere of the bond"),
    Variable("bond_model", ("bond",), "i1", "1",
             "bond model: 0 parallel, 1 contact, 2 cohesive"),
    Variable("bond_radius", ("bond",), "f8", "m", "bond radius Rb"),
    Variable("bond_tensile_strength", ("bond",), "f8", "Pa",
             "tensile strength (contact bonds: strength force over pi Rb^2)"),
    Variable("bond_shear_strength", ("bond",), "f8", "Pa",
             "shear strength (contact bonds: strength force over pi Rb^2)"),
    Variable("template_of", ("body",), "i8", "1", "clump template of the body (templates group)"),
    Variable("body_mass", ("body",), "f8", "kg", "mass of the rigid body"),
    Variable("body_inertia", ("body", "xyz"), "f8", "kg m^2",
             "principal moments of inertia of the body (ascending; body frame axes x, y, z)"),
    Variable("time", _F, "f8", "s", "simulated time of the frame (NaN: frame not complete)",
             fill=float("nan")),
    Variable("step", _F, "i8", "1", "time step number of the frame"),
    Variable("position", _F + ("sphere", "xyz"), "f8", "m", "sphere centre"),
    Variable("velocity", _F + ("sphere", "xyz"), "f8", "m/s", "sphere velocity"),
    Variable("angular_velocity", _F + ("sphere", "xyz"), "f8", "rad/s",
             "sphere angular velocity (global frame)"),
    Variable("orientation", _F + ("body", "quat"), "f8", "1",
             "rigid body orientation, unit quaternion w, x, y, z"),
    Variable("body_position", _F + ("body", "xyz"), "f8", "m", "rigid body centroid",
             fill=float("nan")),
    Variable("bond_intact", _F + ("bond",), "i1", "1", "1 while the bond is intact, 0 broken"),
    Variable("wall_position", _F + ("wall", "xyz"), "f8", "m", "wall reference point"),
    Variable("wall_force", _F + ("wall", "xyz"), "f8", "N",
             "total force exerted by the spheres on the wall"),
)

_C = ("contact",)
CONTACT_VARIABLES = (
    Variable("frame_start", _F, "i8", "1", "index of the frame's first contact"),
    Variable("frame_count", _F, "i8", "1", "number of contacts of the frame"),
    Variable("i", _C, "i8", "1", "sphere index"),
    Variable("j", _C, "i8", "1", "other sphere index, or wall w as -(w+1)"),
    Variable("point", _C + ("xyz",), "f8", "m", "contact point"),
    Variable("normal_force", _C + ("xyz",), "f8", "N", "normal contact force on sphere i"),
    Variable("tangential_force", _C + ("xyz",), "f8", "N",
             "tangential contact force on sphere i"),
    Variable("bonded", _C, "i1", "1", "1 if the pair is bonded"),
)

_S = ("sample",)
HISTORY_VARIABLES = (
    Variable("time", _S, "f8", "s", "simulated time of the sample (NaN: not complete)",
             fill=float("nan")),
    Variable("step", _S, "i8", "1", "time step number of the sample"),
    Variable("kinetic_energy", _S, "f8", "J", "kinetic energy, translation and rotation"),
    Variable("elastic_energy", _S, "f8", "J", "elastic energy stored in contacts and bonds"),
    Variable("contact_count", _S, "i8", "1", "number of contacts"),
    Variable("broken_bonds", _S, "i8", "1", "bonds broken so far (events recorded)"),
    Variable("wall_force", _S + ("wall", "xyz"), "f8", "N",
             "total force exerted by the spheres on the wall"),
    Variable("wall_displacement", _S + ("wall", "xyz"), "f8", "m",
             "wall displacement from its initial position"),
    Variable("load", _S, "f8", "N", "applied load of the loading operation (NaN: none)",
             fill=float("nan")),
)

_E = ("event",)
EVENT_VARIABLES = (
    Variable("step", _E, "i8", "1", "time step of the bond break"),
    Variable("time", _E, "f8", "s", "simulated time of the bond break", fill=float("nan")),
    Variable("bond", _E, "i8", "1", "bond index"),
    Variable("mode", _E, "i1", "1", "failure mode: 0 tension, 1 shear"),
    Variable("position", _E + ("xyz",), "f8", "m", "bond centre when it broke"),
    Variable("normal_stress", _E, "f8", "Pa", "normal stress sigma at the break"),
    Variable("shear_stress", _E, "f8", "Pa", "shear stress tau at the break"),
)

CHECKPOINT_SCALARS = (
    Variable("step", (), "i8", "1", "step of the checkpoint; -1: empty or being written"),
    Variable("time", (), "f8", "s", "simulated time of the checkpoint"),
    Variable("dt", (), "f8", "s", "time step at the checkpoint"),
    Variable("frame_index", (), "i8", "1",
             "index of the frame written at the checkpoint's step, -1 if none"),
)

CHECKPOINT_VARIABLES = (
    Variable("current", (), "i1", "1",
             "slot holding the latest complete checkpoint: 0 or 1, -1 for none"),
)
#: the checkpoint's two slots (subgroups of ``checkpoint``), written in turn
CHECKPOINT_SLOTS = ("slot0", "slot1")

TEMPLATE_VARIABLES = (
    Variable("template_name", ("template",), "str", "1", "template name"),
    Variable("member_start", ("template",), "i8", "1", "index of the template's first member"),
    Variable("member_count", ("template",), "i8", "1", "number of members of the template"),
    Variable("member_center", ("member", "xyz"), "f8", "m",
             "member centre in the body's principal frame, relative to the centroid: "
             "position = body_position + R(orientation) member_center"),
    Variable("member_radius", ("member",), "f8", "m", "member radius"),
)

GROUPS = {"/": ROOT_VARIABLES, "contacts": CONTACT_VARIABLES, "history": HISTORY_VARIABLES,
          "events": EVENT_VARIABLES, "templates": TEMPLATE_VARIABLES,
          "checkpoint": CHECKPOINT_VARIABLES,
          "checkpoint/slot0": CHECKPOINT_SCALARS, "checkpoint/slot1": CHECKPOINT_SCALARS}

#: root attributes every run file has
ROOT_ATTRIBUTES = {
    "schema": f"always {SCHEMA!r}",
    "schema_version": f"integer, {SCHEMA_VERSION} for this layout",
    "version": "BallastDEM version that wrote the file",
    "scene": "the scene as TOML text (Scene.to_toml)",
    "seed": "random seed of the simulation",
    "units": "always 'SI'",
    "dt": "time step at the start of the run [s]",
    "start_step": "step of the first frame",
    "frame_every": "steps between frames",
    "history_every": "steps between history samples",
    "checkpoint_every": "frames between checkpoints (0: none)",
    "created": "UTC time the file was created, ISO 8601",
    "writer_pid": "process id of the writer",
    "writer_host": "host name of the writer",
}

#: units of checkpoint arrays whose names are known; others get their units from the
#: Simulation's layout when it gives them, else "unknown"
CHECKPOINT_UNITS = {"position": "m", "velocity": "m/s", "angular_velocity": "rad/s",
                    "radius": "m", "external_force": "N", "force": "N", "torque": "N m",
                    "orientation": "1", "inverse_mass": "1/kg", "mass": "kg",
                    # the short names of ballast.Simulation's state arrays
                    "x": "m", "v": "m/s", "w": "rad/s", "f": "N", "t": "N m", "fext": "N",
                    "pair_i": "1", "pair_j": "1", "wall_sphere": "1", "wall_index": "1",
                    "wall_key": "1"}


def checkpoint_trailing_dims(name, trailing):
    """Dimension names of a checkpoint array's trailing axes.

    An axis of size 3 is ``xyz`` and of size 4 ``quat`` (the root dimensions) the first time
    it occurs; any other axis gets its own fixed dimension ``ckpt_<name>_<axis>``.
    """
    dims, used = [], set()
    for axis, n in enumerate(trailing, start=1):
        shared = {3: "xyz", 4: "quat"}.get(int(n))
        if shared and shared not in used:
            dims.append(shared)
            used.add(shared)
        else:
            dims.append(f"ckpt_{name}_{axis}")
    return tuple(dims)


# ----------------------------------------------------------------------------------- opening
def _h5py():
    import h5py
    return h5py


def open_h5(path):
    """Open a run file read-only with h5py in SWMR read mode (works on every state of file)."""
    h5py = _h5py()
    path = os.fspath(path)
    if not os.path.exists(path):
        raise RunFileError(f"run file '{path}' does not exist")
    try:
        f = h5py.File(path, "r", **READ_KWARGS)
    except OSError as exc:
        raise RunFileError(f"cannot open run file '{path}': {exc}") from None
    if "schema" not in f.attrs or _str(f.attrs["schema"]) != SCHEMA:
        found = _str(f.attrs["schema"]) if "schema" in f.attrs else "no 'schema' attribute"
        f.close()
        raise RunFileError(f"'{path}' is not a {SCHEMA} file ({found})")
    return f


def _str(v):
    v = _scalar(v)
    return v.decode() if isinstance(v, bytes) else str(v)


def _scalar(v):
    """An attribute value as a Python scalar (h5netcdf may store a number as a 1-element array)."""
    if isinstance(v, np.ndarray) and v.size == 1:
        return v.reshape(-1)[0].item()
    if isinstance(v, np.generic):
        return v.item()
    return v


def _complete_count(time_values):
    """Number of leading entries whose time is written (finite)."""
    t = np.asarray(time_values, dtype=float)
    bad = np.flatnonzero(~np.isfinite(t))
    return int(bad[0]) if bad.size else len(t)


def open_group(path, group=None, complete=True):
    """One group of a run file as an `xarray.Dataset`, opened in SWMR read mode.

    ``group``: None or "/" for the frames, or "contacts", "history", "events",
    "checkpoint/slot0", "checkpoint/slot1" (for a checkpoint, `read_checkpoint` is simpler).
    With ``complete=True`` a frame or history sample whose ``time`` is not yet written is left
    out (and so are contacts past the last complete frame). The data are read lazily; each call
    sees the file as it is now, so reopen to follow a run that is being written. Close the
    dataset when done.
    """
    import xarray as xr
    path = os.fspath(path)
    open_h5(path).close()     # clear errors for a missing or foreign file
    grp = None if group in (None, "/") else group
    for attempt in range(50):
        try:
            ds = xr.open_dataset(path, engine="h5netcdf", group=grp,
                                 driver_kwds=dict(READ_KWARGS), cache=False)
            break
        except ValueError as exc:
            # the variables along an unlimited dimension are resized one by one, so a reader
            # may catch them at different lengths between two flushes: look again
            if "conflicting sizes" not in str(exc) or attempt == 49:
                raise
            _time.sleep(0.01)
    if not complete:
        return ds
    if grp is None:
        ds = ds.isel(frame=slice(0, _complete_count(ds["time"].values)))
    elif grp == "contacts":
        with open_h5(path) as f:
            n = _complete_count(f["time"][...])
            start = f["contacts/frame_start"][:n]
            count = f["contacts/frame_count"][:n]
        end = int(start[-1] + count[-1]) if n else 0
        ds = ds.isel(frame=slice(0, n), contact=slice(0, end))
    elif grp == "history":
        ds = ds.isel(sample=slice(0, _complete_count(ds["time"].values)))
    elif grp == "events":
        ds = ds.isel(event=slice(0, _complete_count(ds["time"].values)))
    return ds


def open_frames(path):
    """The frames (root group) of a run file as an `xarray.Dataset` (see `open_group`).

    Dimensions ``frame, sphere, body, bond, wall, xyz, quat``; ``time`` and ``step`` are
    coordinates along ``frame``. Only complete frames are included.
    """
    return open_group(path, None)


def frame_contacts(contacts, k):
    """The contacts of frame ``k`` from the ``contacts`` group Dataset (`open_group`)."""
    s = int(contacts["frame_start"][k])
    c = int(contacts["frame_count"][k])
    return contacts.drop_dims("frame").isel(contact=slice(s, s + c))


def read_scene_text(path):
    """The scene of a run as TOML text (root attribute ``scene``; `Scene.from_toml_string`)."""
    with open_h5(path) as f:
        return _str(f.attrs["scene"])


# -------------------------------------------------------------------------------- checkpoint
def _checkpoint_slot(f):
    """(slot group, step) of the latest complete checkpoint, or (None, -1)."""
    g = f["checkpoint"]
    cur = int(g["current"][()])
    order = [cur, 1 - cur] if cur in (0, 1) else []
    for k in order:       # 'current' first; the other slot if 'current' was being switched
        sg = g[CHECKPOINT_SLOTS[k]]
        step = int(sg["step"][()])
        if step >= 0:
            return sg, step
    return None, -1


def read_checkpoint(path, retries=20):
    """The latest complete checkpoint of a run file.

    Returns a dict with one numpy array per checkpoint array (dtype and bytes as written) and
    ``"scalars"``: ``{"step": int, "time": float, "dt": float, "frame_index": int, "seed": int}``
    (``seed`` is the run's, from the root attributes). Works on a
    closed file, on a file being written (a slot rewritten while it is read is read again) and
    on a crashed writer's file, where a checkpoint cut short by the crash leaves the previous
    one readable. Raises `RunFileError` when the file holds no complete checkpoint.
    """
    path = os.fspath(path)
    for _ in range(retries):
        with open_h5(path) as f:
            sg, step = _checkpoint_slot(f)
            if sg is None:
                break
            out = {}
            for name in _str(sg.attrs.get("arrays", "")).split():
                ds = sg[name]
                a = ds[...]
                want = np.dtype(_str(ds.attrs.get("numpy_dtype", a.dtype.str)))
                out[name] = a if a.dtype == want else a.astype(want)
            scalars = {"step": step, "time": float(sg["time"][()]), "dt": float(sg["dt"][()]),
                       "frame_index": int(sg["frame_index"][()]),
                       "seed": int(_scalar(f.attrs.get("seed", -1)))}
            sg["step"].refresh()
            if int(sg["step"][()]) == step:       # the slot was not rewritten while we read
                out["scalars"] = scalars
                return out
        _time.sleep(0.01)
    else:
        raise RunFileError(f"the checkpoint of run file '{path}' kept changing while it was "
                           "read")
    raise RunFileError(f"run file '{path}' holds no complete checkpoint (none was written)")


# ----------------------------------------------------------------------------------- describe
def _superblock_flags(path):
    """HDF5 file consistency flags of a version 2/3 superblock, or None if not found.

    Bit 0 is set while the file is open for writing and bit 2 while it is open for SWMR
    writing; HDF5 clears them on a clean close, so a crashed writer leaves them set.
    """
    sig = b"\x89HDF\r\n\x1a\n"
    with open(path, "rb") as fh:
        for offset in (0, 512, 1024, 2048, 4096, 8192):   # the superblock follows a userblock
            fh.seek(offset)
            head = fh.read(12)
            if head[:8] == sig:
                return head[11] if head[8] >= 2 and len(head) == 12 else None
    return None


def _write_state(path, f=None):
    """("closed" | "open" | "crashed" | "unknown", detail) for a run file.

    A file whose writer is still running or was killed keeps HDF5's "open for write" flag
    (so a plain, non-SWMR open fails); the writer's pid and host (root attributes) then tell a
    running writer from a dead one. The flag is read from the superblock itself, because in a
    process that already has the file open HDF5 shares that handle and a plain open succeeds.
    """
    from . import writer as _writer
    real = os.path.realpath(path)
    if real in _writer._OPEN_FILES:
        return "open", "being written by this process"
    flags = _superblock_flags(path)
    if flags is None:       # not a superblock we know: ask HDF5 with a plain open
        try:
            _h5py().File(path, "r").close()
            flags = 0
        except OSError as exc:
            msg = str(exc).lower()
            if "already open for write" not in msg and "lock" not in msg:
                return "unknown", f"a plain open fails: {exc}"
            flags = 1
    if not flags & 0b101:
        return "closed", "closed cleanly"
    own = f is None
    if own:
        f = open_h5(path)
    try:
        pid = int(_scalar(f.attrs.get("writer_pid", -1)))
        host = _str(f.attrs.get("writer_host", ""))
    finally:
        if own:
            f.close()
    if host == socket.gethostname() and pid > 0:
        try:
            os.kill(pid, 0)
            alive = True
        except ProcessLookupError:
            alive = False
        except PermissionError:
            alive = True
        if alive:
            return "open", f"being written (writer pid {pid})"
        return "crashed", (f"not closed cleanly: writer pid {pid} is gone (killed or crashed); "
                           "every flushed frame is readable with swmr=True")
    return "open", (f"open for write or not closed cleanly (writer pid {pid} on host "
                    f"'{host}'); read it with swmr=True")


def _size(nbytes):
    for unit in ("B", "KiB", "MiB", "GiB"):
        if nbytes < 1024 or unit == "GiB":
            return f"{nbytes:.0f} {unit}" if unit == "B" else f"{nbytes:.1f} {unit}"
        nbytes /= 1024


def _format_lines(path):
    """Groups and variables actually in the file: dims (sizes) and units."""
    import h5netcdf
    lines = []
    with h5netcdf.File(os.fspath(path), "r", **READ_KWARGS) as f:
        def walk(g, name):
            if name == "/checkpoint/" + CHECKPOINT_SLOTS[1]:
                lines.append(f"  {name}   same variables as /checkpoint/{CHECKPOINT_SLOTS[0]}")
                return
            dims = ", ".join(f"{d}={g.dimensions[d].size}"
                             f"{' (unlimited)' if g.dimensions[d].isunlimited() else ''}"
                             for d in g.dimensions)
            lines.append(f"  {name}" + (f"   dims: {dims}" if dims else ""))
            for key, v in g.variables.items():
                dt = "string" if v.dtype == object or v.dtype.kind in "OSU" else str(v.dtype)
                lines.append(f"    {key}({', '.join(v.dimensions)}) {dt} "
                             f"[{_str(v.attrs.get('units', '?'))}]")
            for sub in g.groups.values():
                walk(sub, "/" + sub.name.strip("/"))
        walk(f, "/")
    return lines


def describe(path):
    """A human-readable summary of a run file (``ballast info``); works while it is written."""
    path = os.fspath(path)
    with open_h5(path) as f:     # first: clear errors for a missing or foreign file
        _, detail = _write_state(path, f)
        a = {k: _scalar(v) for k, v in f.attrs.items() if k != "scene"}
        t = f["time"][...]
        n = _complete_count(t)
        steps = f["step"][:n]
        ns, nw = f["radius"].shape[0], f["wall_name"].shape[0]
        nb, nbond = f["orientation"].shape[1], f["bond_intact"].shape[1]
        walls = [_str(w) for w in f["wall_name"][...]]
        counts = f["contacts/frame_count"][:n]
        recorded = int(_scalar(f["contacts"].attrs.get("recorded", 1)))
        ht = f["history/time"][...]
        nh = _complete_count(ht)
        ne = _complete_count(f["events/time"][...])
        sg, ck = _checkpoint_slot(f)
        if sg is not None:
            ck_time, ck_frame = float(sg["time"][()]), int(sg["frame_index"][()])
    lines = [f"run file {path} ({_size(os.path.getsize(path))})",
             f"  schema {a['schema']} version {a['schema_version']}, written by BallastDEM "
             f"{a.get('version', '?')}",
             f"  state: {detail}"]
    if n:
        lines.append(f"  frames: {n}, step {int(steps[0])} .. {int(steps[-1])}, time "
                     f"{t[0]:.6g} .. {t[n - 1]:.6g} s, every {a.get('frame_every', '?')} steps"
                     + (f" ({len(t) - n} incomplete)" if len(t) > n else ""))
    else:
        lines.append("  frames: 0")
    lines.append(f"  spheres: {ns}, bodies: {nb}, bonds: {nbond}")
    lines.append(f"  walls: {nw}" + (f" ({', '.join(walls)})" if walls else ""))
    if not recorded:
        lines.append("  contacts: not recorded")
    elif n:
        lines.append(f"  contacts per frame: min {int(counts.min())}, mean {counts.mean():.1f}, "
                     f"max {int(counts.max())}")
    if nh:
        lines.append(f"  history: {nh} samples, time {ht[0]:.6g} .. {ht[nh - 1]:.6g} s, every "
                     f"{a.get('history_every', '?')} steps")
    else:
        lines.append("  history: 0 samples")
    lines.append(f"  events: {ne} bond breaks")
    lines.append(f"  checkpoint: step {ck} (time {ck_time:.6g} s, frame {ck_frame})"
                 if ck >= 0 else "  checkpoint: none")
    lines.append(f"  seed {a.get('seed', '?')}, dt {float(a.get('dt', float('nan'))):.6g} s, "
                 f"units {a.get('units', '?')}")
    lines.append(f"format ({SCHEMA} v{SCHEMA_VERSION}, see docs/run-file.md; every variable has "
                 "a 'units' attribute; read with swmr=True):")
    lines += _format_lines(path)
    return "\n".join(lines)
