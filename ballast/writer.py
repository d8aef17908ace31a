"""`RunWriter`: the operation that writes a simulation's run file (schema ``ballastdem-run`` v1).

The file is HDF5 laid out as netCDF4 and written in SWMR mode, so other processes can read it
while it grows, and a writer killed at any moment leaves a file holding every frame flushed
before the kill. The file is created as ``PATH.part`` and renamed to ``PATH`` (atomically)
once it is in SWMR mode with its first frame, history sample and checkpoint flushed, so a kill
during start-up leaves no ``PATH`` at all (an old file of that name is removed first), never
one that no reader opens. Every dataset with data carries an HDF5 Fletcher32 checksum per
chunk: a damaged chunk is reported by the readers (`RunFileError` naming the dataset), not
returned. The layout and the rules are in ``docs/run-file.md``; the variable tables are
in `ballast.runfile` (whose `checkpoint` module writes the checkpoint group).

Example
-------
>>> import ballast, h5py
>>> scene = ballast.Scene()
>>> _ = scene.add_material("granite", density=2700.0, normal_stiffness=1e4)
>>> _ = scene.add_sphere((0, 0, 0.05), 0.02, "granite")
>>> sim = ballast.Simulation(scene, progress=False)
>>> writer = ballast.RunWriter("drop.h5", every=100)
>>> sim.add(writer)                                 # writes the initial frame
RunWriter('drop.h5', every=100, history_every=10, 1 frames, open)
>>> sim.run(steps=1000)
>>> writer.close()
>>> h5py.File("drop.h5", "r")["time"].shape        # the initial frame and one per 100 steps
(11,)

Write order (what makes reading during the run safe): for a frame, the contacts are appended
first, then the per-frame arrays, the file is flushed, then ``time`` is written, then the file is
flushed again (HDF5 writes raw chunks when its cache evicts them: without the first flush the
time could reach a reader before the data); a reader treats
a frame whose ``time`` is still NaN (the fill value) as not yet written. History samples and
events follow the same rule. The checkpoint has two slots (``checkpoint/slot0``, ``slot1``)
used in turn: the slot not holding the latest checkpoint gets ``step = -1`` (flushed), then its
arrays and scalars (flushed), then its ``step`` and ``checkpoint/current`` (flushed). A writer
killed while writing a checkpoint so leaves the previous one intact.
"""
from __future__ import annotations

import atexit
import datetime as _dt
import os
import socket
import weakref

import numpy as np

from . import runfile as rf
from .operations import Operation, Periodic
from .bonds import MODELS
from .runfile import RunFileError

#: writers with an open file, closed at interpreter exit so their files end closed cleanly
_LIVE = weakref.WeakSet()


@atexit.register
def _close_all():
    for w in list(_LIVE):
        try:
            w.close()
        except Exception:      # pragma: no cover - nothing more can be done at exit
            pass


class RunWriter(Operation):
    """Write frames, a dense history, bond-break events and a restart checkpoint to HDF5.

    Parameters
    ----------
    path : str or path-like
        The run file to create.
    every : int
        Steps between frames (frames fall on multiples of ``every``; the initial frame is
        written when the writer is attached, whatever its step).
    history_every : int or None
        Steps between history samples; None means ``max(every // 10, 1)``.
    contacts : bool
        Record the contacts of every frame (group ``contacts``).
    checkpoint_every : int
        Frames between checkpoints (the checkpoint is overwritten each time); 0 or None: no
        checkpoint. `finish` also writes one when the state advanced since the last.
    overwrite : bool
        Replace an existing file; with False an existing ``path`` is an error.
    contact_chunk : int
        Chunk length of the flat contact arrays. Keep it at most about the number of contacts
        per frame: with SWMR the space of a rewritten compressed chunk is not reused.
    compression : int
        gzip level (with shuffle) of the sphere and contact arrays; 0 for none.
    """

    def __init__(self, path, every=100, history_every=None, contacts=True, checkpoint_every=1,
                 overwrite=True, contact_chunk=4096, compression=1):
        self.path = os.fspath(path)
        self.every = _positive_int(every, "every")
        self.history_every = (max(self.every // 10, 1) if history_every is None
                              else _positive_int(history_every, "history_every"))
        self.contacts = bool(contacts)
        if checkpoint_every is None or checkpoint_every == 0:
            self.checkpoint_every = 0
        else:
            self.checkpoint_every = _positive_int(checkpoint_every, "checkpoint_every")
        self.overwrite = bool(overwrite)
        self.contact_chunk = _positive_int(contact_chunk, "contact_chunk")
        self.compression = int(compression)
        self.frame_trigger = Periodic(self.every)
        self.history_trigger = Periodic(self.history_every)
        self.frames_written = 0
        self.samples_written = 0
        self.events_written = 0
        self.contacts_written = 0
        self.last_frame_step = None
        self.last_sample_step = None
        self.last_checkpoint_step = None
        self._h5 = None
        self._nc = None
        self._ds = {}
        self._layout = {}
        self._first_state = None
        self._checkpoint = None
        self._part = self.path + ".part"
        self._check_path()

    # ------------------------------------------------------------------ Operation interface
    def next_step(self, step):
        """The next step after ``step`` at which a frame or a history sample is due."""
        return min(self.frame_trigger.next_step(step), self.history_trigger.next_step(step))

    def attach(self, sim):
        """Create the file with every group, variable and attribute, switch SWMR on, and write
        the initial frame, history sample and checkpoint at ``sim.step``."""
        if self._h5 is not None:
            raise RuntimeError(f"RunWriter('{self.path}') is already attached to a simulation")
        self._create(sim)
        try:
            self._write_frame(sim)
            self._write_sample(sim)
            self.flush()
            if self.checkpoint_every:
                self._write_checkpoint(sim, self._first_state)
            self._first_state = None
        finally:
            # the file is created as PATH.part and takes its name only now, in SWMR mode
            # with the first frame and checkpoint flushed: a writer killed at any moment
            # leaves either no PATH or one that every reader opens (docs/run-file.md)
            os.replace(self._part, self.path)

    def act(self, sim):
        """Write a frame and/or a history sample if one is due at ``sim.step``."""
        if self._h5 is None:
            return
        s = int(sim.step)
        frame = self.frame_trigger(s) and s != self.last_frame_step
        sample = self.history_trigger(s) and s != self.last_sample_step
        if not (frame or sample):
            return
        if frame:
            self._write_frame(sim)
        if sample:
            self._write_sample(sim)
        self.flush()
        k = self.frames_written - 1          # index of the frame just written
        if frame and self.checkpoint_every and k % self.checkpoint_every == 0:
            self._write_checkpoint(sim)

    def finish(self, sim):
        """End of a `run` call: write a final frame (and history sample) if the step advanced
        since the last frame, a checkpoint if the state advanced since the last one (and is
        finite), and flush."""
        if self._h5 is None:
            return
        s = int(sim.step)
        if self.last_frame_step is None or s > self.last_frame_step:
            self._write_frame(sim)
            if s != self.last_sample_step:
                self._write_sample(sim)
        self.flush()
        if self.checkpoint_every and s != self.last_checkpoint_step and _finite_state(sim):
            self._write_checkpoint(sim)

    def close(self):
        """Flush and close the file (it is then closed cleanly: a plain HDF5 open works)."""
        if self._h5 is None:
            return
        try:
            self._h5.flush()
            self._nc.close()
            self._h5.close()
        finally:
            # an HDF5 file opened again in this process shares the writer's handle, so
            # `runfile.describe` cannot see the flag: it asks the registry
            rf.mark_closed(self.path)
            _LIVE.discard(self)
            self._h5 = self._nc = None
            self._ds = {}

    # ------------------------------------------------------------------------ public extras
    def flush(self):
        """Publish everything written so far to readers (HDF5 flush)."""
        if self._h5 is not None:
            self._h5.flush()

    @property
    def attached(self):
        """True while the file is open for writing."""
        return self._h5 is not None

    def bond_events(self, events):
        """`Operation.bond_events`: append the simulation's bond breaks while attached."""
        if self._h5 is not None:
            self.add_events(events["step"], events["time"], events["bond"], events["mode"],
                            events["position"], events["normal_stress"],
                            events["shear_stress"])

    def add_events(self, step, time, bond, mode, position, normal_stress, shear_stress):
        """Append bond-break events (group ``events``) and flush.

        ``bond`` (E,) bond indices; ``mode`` (E,) 0 tension, 1 shear; ``position`` (E, 3) [m];
        ``normal_stress``, ``shear_stress`` (E,) [Pa]; ``step`` and ``time`` [s] per event or
        one value for all. ``time`` is written last.
        """
        if self._h5 is None:
            raise RuntimeError("the RunWriter is not attached (or already closed)")
        bond = np.atleast_1d(np.asarray(bond, dtype=np.int64))
        n = len(bond)
        if n == 0:
            return
        col = {"step": np.broadcast_to(np.asarray(step, np.int64), (n,)),
               "time": np.broadcast_to(np.asarray(time, np.float64), (n,)),
               "bond": bond,
               "mode": np.broadcast_to(np.asarray(mode, np.int8), (n,)),
               "position": np.broadcast_to(np.asarray(position, np.float64), (n, 3)),
               "normal_stress": np.broadcast_to(np.asarray(normal_stress, np.float64), (n,)),
               "shear_stress": np.broadcast_to(np.asarray(shear_stress, np.float64), (n,))}
        e0 = self.events_written
        self._resize("events/event", e0 + n)
        for v in rf.EVENT_VARIABLES:
            if v.name != "time":
                self._ds["events/" + v.name][e0:e0 + n] = col[v.name]
        self.flush()                          # the rows' data before their time (see frames)
        self._ds["events/time"][e0:e0 + n] = col["time"]
        self.events_written = e0 + n
        self.flush()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        state = "open" if self._h5 is not None else "closed"
        return (f"RunWriter('{self.path}', every={self.every}, history_every="
                f"{self.history_every}, {self.frames_written} frames, {state})")

    # ------------------------------------------------------------------------- file layout
    def _check_path(self):
        p = self.path
        parent = os.path.dirname(os.path.abspath(p))
        if os.path.isdir(p):
            raise RunFileError(f"cannot create run file '{p}': it is a directory")
        if not os.path.isdir(parent):
            raise RunFileError(f"cannot create run file '{p}': the directory '{parent}' "
                               "does not exist")
        if os.path.exists(p) and not self.overwrite:
            raise RunFileError(f"run file '{p}' exists (pass overwrite=True to replace it)")
        if os.path.exists(p) and not os.path.isfile(p):
            raise RunFileError(f"cannot create run file '{p}': it exists and is not a regular "
                               "file (a FIFO or a device?)")

    def _create(self, sim):
        import h5netcdf
        import h5py
        self._check_path()
        self._part = self.path + ".part"
        try:
            if os.path.isfile(self.path):
                os.unlink(self.path)       # replaced: no stale run under the name meanwhile
            h5 = h5py.File(self._part, "w", libver=rf.WRITE_LIBVER, track_order=True)
        except OSError as exc:
            raise RunFileError(f"cannot create run file '{self.path}': {exc}") from None
        try:
            nc = h5netcdf.File(h5, "w")
            self._define(nc, sim)
            h5.swmr_mode = True      # nothing may be created after this line
        except BaseException:
            h5.close()
            try:
                os.unlink(self._part)
            except OSError:
                pass
            raise
        self._h5, self._nc = h5, nc
        rf.mark_writing(self.path)
        _LIVE.add(self)
        self._ds = {}
        for group, variables in rf.GROUPS.items():
            if group.startswith("checkpoint"):
                continue                 # the checkpoint's own (CheckpointSlots)
            for v in variables:
                key = rf.key(group, v)
                self._ds[key] = h5[key]
        self._checkpoint = rf.CheckpointSlots(h5, self._layout, self.flush) \
            if self.checkpoint_every else None
        # unlimited dimension (path of its scale) -> the datasets along it, and their axis
        self._along = {}
        for dim, group in rf.UNLIMITED.items():
            scale = dim if group == "/" else f"{group}/{dim}"
            self._along[scale] = [(self._ds[key], axis) for key, axis in rf.along(dim)
                                  if key in self._ds] + [(h5[scale], 0)]

    def _resize(self, scale, size):
        """Set the length of an unlimited dimension on every dataset along it (what h5netcdf's
        resize_dimension does, without looking the datasets up again each time)."""
        for ds, axis in self._along[scale]:
            ds.resize(size, axis=axis)

    def _define(self, nc, sim):
        n = int(sim.n_spheres)
        w = int(sim.n_walls)
        nb = int(sim.n_bodies)
        nbond = int(sim.n_bonds)
        nc.dimensions = {"frame": None, "sphere": n, "body": nb, "bond": nbond, "wall": w,
                         "xyz": 3, "quat": 4}
        z = dict(compression="gzip", compression_opts=self.compression, shuffle=True) \
            if self.compression > 0 else {}
        sizes = {"frame": 1, "sphere": n, "body": nb, "bond": nbond, "wall": w, "xyz": 3,
                 "quat": 4, "contact": self.contact_chunk}
        compressed = {"position", "velocity", "angular_velocity", "orientation", "i", "j",
                      "point", "normal_force", "tangential_force", "bonded"}
        series_chunk = 512     # 1-d series along an unlimited dim: uncompressed, in place

        def chunks(v):
            if v.dims and v.dims[0] in ("frame", "sample", "event") and len(v.dims) == 1:
                return (series_chunk,)
            if v.dims and v.dims[0] in ("sample", "event"):
                return (64,) + tuple(max(sizes[d], 1) for d in v.dims[1:])
            return tuple(max(sizes[d], 1) for d in v.dims)

        def make(group, v, data=None):
            # every dataset with data carries a Fletcher32 checksum per chunk (HDF5 filter;
            # it needs chunked storage), so a reader reports a damaged chunk instead of
            # returning it; scalars and empty arrays cannot be chunked, and HDF5 refuses
            # filters on variable-length strings (the labels xyz, quat, wall_name ...)
            kw = {}
            if v.dtype == "str":
                return rf.create_variable(group, v, data)
            if v.dims and v.dims[0] in rf.UNLIMITED:
                kw["chunks"] = chunks(v)
                kw.update(rf.schema.CHECKSUM)
                if v.name in compressed:
                    kw.update(z)
            elif v.dims and data is not None and np.size(data):
                shape = np.shape(data)
                rows = max(1, min(shape[0], (1 << 20) // max(1, int(np.prod(shape[1:])))))
                kw["chunks"] = (rows,) + tuple(shape[1:])
                kw.update(rf.schema.CHECKSUM)
            return rf.create_variable(group, v, data, **kw)

        # ---- root: static and per-frame variables
        static = self._static_data(sim, n, w)
        for v in rf.ROOT_VARIABLES:
            var = make(nc, v, static.get(v.name))
            if v.dims[:1] == ("frame",) and v.name not in ("time", "step"):
                var.attrs["coordinates"] = "time step"
        # ---- contacts
        g = nc.create_group("contacts")
        g.dimensions = {"contact": None}
        g.attrs["recorded"] = int(self.contacts)
        g.attrs["description"] = ("flat contact list; frame k's contacts are "
                                  "contact[frame_start[k] : frame_start[k] + frame_count[k]]")
        for v in rf.CONTACT_VARIABLES:
            make(g, v)
        # ---- history
        g = nc.create_group("history")
        g.dimensions = {"sample": None}
        g.attrs["every"] = self.history_every
        for v in rf.HISTORY_VARIABLES:
            var = make(g, v)
            if v.name not in ("time", "step"):
                var.attrs["coordinates"] = "time step"
        # ---- events
        g = nc.create_group("events")
        g.dimensions = {"event": None}
        g.attrs["description"] = "one row per bond break"
        for v in rf.EVENT_VARIABLES:
            make(g, v)
        # ---- clump templates (members in the body frame; docs/run-file.md)
        tdata = sim.template_data()
        g = nc.create_group("templates")
        g.dimensions = {"template": len(tdata.get("template_name", ())),
                        "member": len(tdata.get("member_radius", ()))}
        for v in rf.TEMPLATE_VARIABLES:
            make(g, v, tdata.get(v.name))
        # ---- checkpoint: two slots, written in turn (the simulation's layout)
        self._layout = rf.checkpoint_layout(sim.checkpoint_layout()) \
            if self.checkpoint_every else {}
        first_len = {}
        if self._layout:
            state = self._first_state = sim.checkpoint_state()
            first_len = {k: len(np.asarray(state[k])) for k in self._layout if k in state}
        rf.define_checkpoint(nc, self._layout, first_len)
        # ---- root attributes (the schema's, then the simulation's run_info)
        from ._version import __version__
        attrs = {"schema": rf.SCHEMA, "schema_version": rf.SCHEMA_VERSION,
                 "version": __version__, "scene": sim.scene.to_toml(), "seed": int(sim.seed),
                 "units": "SI", "dt": float(sim.dt), "start_step": int(sim.step),
                 "frame_every": self.every, "history_every": self.history_every,
                 "checkpoint_every": self.checkpoint_every,
                 "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                 "writer_pid": os.getpid(), "writer_host": socket.gethostname()}
        for key, value in attrs.items():
            nc.attrs[key] = value
        for key, value in self._run_info(sim).items():
            if key in attrs:
                if value == attrs[key]:
                    continue
                key = "run_" + key
            nc.attrs[key] = value

    @staticmethod
    def _static_data(sim, n, w):
        sp = sim.spheres
        out = {}
        if int(sim.n_bonds):
            b = sim.bonds
            area = np.where(np.asarray(b.model) == "contact", np.pi * b.radius ** 2, 1.0)
            out = {"bond_i": np.asarray(b.i, np.int64), "bond_j": np.asarray(b.j, np.int64),
                   "bond_model": np.array([MODELS[m] for m in b.model], np.int8),
                   "bond_radius": np.asarray(b.radius, np.float64),
                   "bond_tensile_strength": np.asarray(b.tensile_strength) / area,
                   "bond_shear_strength": np.asarray(b.shear_strength) / area}
        return out | {
            "xyz": np.array(["x", "y", "z"], dtype=object),
            "quat": np.array(["w", "x", "y", "z"], dtype=object),
            "radius": np.asarray(sp.radius, dtype=np.float64).reshape(n),
            "material_of": np.asarray(sp.material, dtype=np.int32).reshape(n),
            "body_of": np.asarray(sp.body, dtype=np.int64).reshape(n),
            "agglomerate_of": np.asarray(sp.agglomerate, dtype=np.int64).reshape(n),
            "wall_name": np.array([str(sim.scene.walls[k].name) for k in range(w)],
                                  dtype=object),
            **sim.body_static_data(),
        }

    @staticmethod
    def _run_info(sim):
        info = sim.run_info()
        out = {}
        for key, value in dict(info).items():
            if value is None:
                continue
            if isinstance(value, (bool, np.bool_)):
                value = int(value)
            elif isinstance(value, (np.integer, np.floating)):
                value = value.item()
            elif not isinstance(value, (int, float, str)):
                value = str(value)
            out[str(key)] = value
        return out

    # ------------------------------------------------------------------------------ writing
    def _write_frame(self, sim):
        ds = self._ds
        k = self.frames_written
        s = int(sim.step)
        # 1. contacts
        c0, m = self.contacts_written, 0
        if self.contacts:
            c = sim.contacts()
            m = len(c["i"])
            if m:
                self._resize("contacts/contact", c0 + m)
                sl = slice(c0, c0 + m)
                ds["contacts/i"][sl] = np.asarray(c["i"], np.int64)
                ds["contacts/j"][sl] = np.asarray(c["j"], np.int64)
                ds["contacts/point"][sl] = np.asarray(c["point"], np.float64)
                ds["contacts/normal_force"][sl] = np.asarray(c["normal_force"], np.float64)
                ds["contacts/tangential_force"][sl] = np.asarray(c["tangential_force"],
                                                                 np.float64)
                ds["contacts/bonded"][sl] = np.asarray(c["bonded"]).astype(np.int8)
        self._frame_contacts = m
        # 2. the frame's arrays
        self._resize("frame", k + 1)
        ds["contacts/frame_start"][k] = c0
        ds["contacts/frame_count"][k] = m
        sp = sim.spheres
        n = ds["position"].shape[1]
        if n:
            ds["position"][k] = np.asarray(sp.position, np.float64)
            ds["velocity"][k] = np.asarray(sp.velocity, np.float64)
            ds["angular_velocity"][k] = np.asarray(sp.angular_velocity, np.float64)
        if ds["orientation"].shape[1]:
            ds["orientation"][k] = np.asarray(sim.bodies.orientation, np.float64)
            ds["body_position"][k] = np.asarray(sim.bodies.position, np.float64)
        if ds["bond_intact"].shape[1]:
            ds["bond_intact"][k] = np.asarray(sim.bonds.intact).astype(np.int8)
        if ds["wall_position"].shape[1]:
            ds["wall_position"][k] = np.asarray(sim.wall_positions(), np.float64)
            ds["wall_force"][k] = np.asarray(sim.wall_forces(), np.float64)
        ds["step"][k] = s
        # 3. time last: a reader takes a frame with a NaN time as not yet written. The flush
        # first: HDF5 writes raw chunks to the file when its cache evicts them, so without it
        # the time's chunk could reach a reader before the arrays' (seen under load)
        self.flush()
        ds["time"][k] = float(sim.time)
        self.contacts_written = c0 + m
        self.frames_written = k + 1
        self.last_frame_step = s

    def _write_sample(self, sim):
        ds = self._ds
        j = self.samples_written
        s = int(sim.step)
        self._resize("history/sample", j + 1)
        e = sim.energies()
        ds["history/step"][j] = s
        ds["history/kinetic_energy"][j] = float(e["kinetic"])
        ds["history/elastic_energy"][j] = float(e["elastic"])
        if s == self.last_frame_step and self.contacts:
            count = self._frame_contacts
        else:
            count = int(sim.n_contacts)
        ds["history/contact_count"][j] = count
        ds["history/broken_bonds"][j] = self.events_written
        # values the operations supply (e.g. a servo's target load [N]); the rest stay NaN
        for name, value in sim.history_values().items():
            key = "history/" + name
            if key not in ds or ds[key].ndim != 1 or name in ("time", "step"):
                raise ValueError(f"an operation provides {name!r}, which is not a scalar "
                                 "history variable of the run file")
            ds[key][j] = float(value)
        if ds["history/wall_force"].shape[1]:
            ds["history/wall_force"][j] = np.asarray(sim.wall_forces(), np.float64)
            ds["history/wall_displacement"][j] = np.asarray(sim.wall_displacements(),
                                                            np.float64)
        self.flush()                          # the sample's data before its time (see frames)
        ds["history/time"][j] = float(sim.time)
        self.samples_written = j + 1
        self.last_sample_step = s

    def _write_checkpoint(self, sim, state=None):
        state = sim.checkpoint_state() if state is None else state
        scalars = state.get("scalars", {})
        step = int(scalars.get("step", sim.step))
        self._checkpoint.write(state, step, scalars.get("time", sim.time),
                               scalars.get("dt", sim.dt),
                               self.frames_written - 1 if step == self.last_frame_step else -1)
        self.last_checkpoint_step = int(sim.step)


def _positive_int(v, name):
    if isinstance(v, bool) or int(v) != v or v < 1:
        raise ValueError(f"{name} must be a positive whole number, got {v!r}")
    return int(v)


def _finite_state(sim):
    sp = sim.spheres
    return bool(np.all(np.isfinite(sp.position)) and np.all(np.isfinite(sp.velocity)))
