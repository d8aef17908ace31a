"""The checkpoint group: restart state in two slots written in turn, and reading it back.

The arrays are whatever the simulation declares (``checkpoint_layout()``: name -> (dtype,
trailing shape[, units])) and gives (``checkpoint_state()``: name -> array, whose first axis
may change length from one checkpoint to the next, plus ``"scalars"``). Nothing here knows
what the arrays mean, so a new piece of state (an operation's, say) is one more entry in the
layout. Writing order (docs/run-file.md, rule 4): the slot that is not ``current`` gets
``step = -1`` (flushed), then its arrays and scalars (flushed), then its ``step`` and
``checkpoint/current`` (flushed), so a writer killed while writing leaves the previous
checkpoint intact.
"""
from __future__ import annotations

import os
import time as _time

import numpy as np

from .errors import RunFileError
from .opening import as_scalar, as_str, damaged, open_h5
from . import schema
from .schema import (CHECKPOINT_SCALARS, CHECKPOINT_SLOTS, CHECKPOINT_UNITS,
                     CHECKPOINT_VARIABLES, checkpoint_trailing_dims, create_variable)


# ------------------------------------------------------------------------------- writing
def checkpoint_layout(spec):
    """The validated layout ``{name: (numpy dtype, trailing shape, units)}`` of a
    simulation's ``checkpoint_layout()`` (units: the spec's third entry, else a known name's
    from `CHECKPOINT_UNITS`, else ``"unknown"``)."""
    layout = {}
    scalars = {v.name for v in CHECKPOINT_SCALARS}
    for name, s in dict(spec).items():
        if not str(name).isidentifier() or name in scalars:
            raise ValueError(f"checkpoint array name {name!r} is not usable (must be an "
                             f"identifier other than {sorted(scalars)})")
        dtype, trailing = np.dtype(s[0]), tuple(int(t) for t in s[1])
        units = s[2] if len(s) > 2 else CHECKPOINT_UNITS.get(name, "unknown")
        layout[str(name)] = (dtype, trailing, str(units))
    return layout


def define_checkpoint(nc, layout, first_len=None):
    """Create the ``checkpoint`` group and its two slots in an h5netcdf file (before SWMR).

    ``first_len``: name -> first-axis length of the first checkpoint (sets the chunk size).
    """
    first_len = first_len or {}
    g = nc.create_group("checkpoint")
    for v in CHECKPOINT_VARIABLES:
        create_variable(g, v)
    g["current"][()] = -1
    g.attrs["arrays"] = " ".join(layout)
    g.attrs["description"] = ("restart state in two slots written in turn; 'current' names "
                              "the slot with the latest complete checkpoint (-1: none)")
    for slot in CHECKPOINT_SLOTS:
        sg = g.create_group(slot)
        sg.dimensions = {f"ckpt_{name}": None for name in layout}
        for name, (dtype, trailing, units) in layout.items():
            dims = (f"ckpt_{name}",) + checkpoint_trailing_dims(name, trailing)
            for d, size in zip(dims[1:], trailing):
                if d.startswith("ckpt_"):
                    sg.dimensions[d] = size
            stored = np.dtype(np.int8) if dtype.kind == "b" else dtype
            # chunks of about the array's first length, at most 256 KiB: uncompressed
            # chunks are allocated whole and rewritten in place
            row = max(int(np.prod(trailing, dtype=np.int64)) * stored.itemsize, 1)
            rows = min(max(first_len.get(name, 0), 64), max(64, (1 << 18) // row))
            var = sg.create_variable(name, dims, stored, chunks=(rows,) + tuple(
                max(int(t), 1) for t in trailing), **schema.CHECKSUM)
            var.attrs["units"] = units
            var.attrs["long_name"] = f"restart state array '{name}'"
            var.attrs["numpy_dtype"] = dtype.str
        for v in CHECKPOINT_SCALARS:
            create_variable(sg, v)
        sg["step"][()] = -1
        sg["frame_index"][()] = -1
        sg.attrs["arrays"] = " ".join(layout)


class CheckpointSlots:
    """Writes checkpoints into the two slots of an open h5py file (SWMR on), in turn.

    ``h5``: the h5py.File; ``layout``: from `checkpoint_layout`; ``flush``: what publishes the
    data to readers (the writer's flush).
    """

    def __init__(self, h5, layout, flush):
        self.layout = dict(layout)
        self.flush = flush
        self.slot = -1          # the slot of the latest checkpoint written here
        self._ds = {}
        self._dim = {}
        for slot in CHECKPOINT_SLOTS:
            p = f"checkpoint/{slot}/"
            for v in CHECKPOINT_SCALARS:
                self._ds[p + v.name] = h5[p + v.name]
            for name in self.layout:
                self._ds[p + name] = h5[p + name]
                self._dim[p + name] = h5[f"{p}ckpt_{name}"]
        self._current = h5["checkpoint/current"]

    def arrays(self, state):
        """The arrays of ``state`` checked against the layout (bool viewed as int8)."""
        out = {}
        for name, (dtype, trailing, _) in self.layout.items():
            if name not in state:
                raise ValueError(f"checkpoint_state() lacks the array '{name}' of its layout")
            a = np.asarray(state[name])
            if a.dtype != dtype or a.shape[1:] != trailing:
                raise ValueError(f"checkpoint array '{name}' is {a.dtype} {a.shape}, the "
                                 f"layout says {dtype} (n, {', '.join(map(str, trailing))})")
            out[name] = a.view(np.int8) if dtype.kind == "b" else a
        return out

    def write(self, state, step, time, dt, frame_index):
        """Write one checkpoint: ``state`` (name -> array, as the layout says), ``step``,
        ``time`` [s], ``dt`` [s], ``frame_index`` (the frame at the same step, -1 if none)."""
        ds = self._ds
        arrays = self.arrays(state)
        slot = 0 if self.slot < 0 else 1 - self.slot        # never the current one
        p = f"checkpoint/{CHECKPOINT_SLOTS[slot]}/"
        ds[p + "step"][()] = -1                 # this slot is invalid while being rewritten
        self.flush()
        for name, a in arrays.items():
            ds[p + name].resize(len(a), axis=0)
            self._dim[p + name].resize(len(a), axis=0)
            if a.size:
                ds[p + name][...] = a
        ds[p + "time"][()] = float(time)
        ds[p + "dt"][()] = float(dt)
        ds[p + "frame_index"][()] = int(frame_index)
        self.flush()
        ds[p + "step"][()] = int(step)          # last: the slot is valid from here on
        self._current[()] = slot
        self.flush()
        self.slot = slot


# ------------------------------------------------------------------------------- reading
def latest_slot(f):
    """(slot group, step) of the latest complete checkpoint of an open file, or (None, -1)."""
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
    try:
        return _read_checkpoint(path, retries)
    except RunFileError:
        raise
    except (OSError, RuntimeError, KeyError, ValueError, TypeError) as exc:
        raise damaged(path, "its checkpoint", exc) from None


def _read_checkpoint(path, retries):
    for _ in range(retries):
        with open_h5(path) as f:
            sg, step = latest_slot(f)
            if sg is None:
                break
            out = {}
            for name in as_str(sg.attrs.get("arrays", "")).split():
                ds = sg[name]
                try:
                    a = ds[...]
                except (OSError, RuntimeError) as exc:      # Fletcher32, filters, cut
                    raise damaged(path, f"checkpoint array '{name}' ({ds.name})",
                                  exc) from None
                want = np.dtype(as_str(ds.attrs.get("numpy_dtype", a.dtype.str)))
                if want.kind == "b" and a.dtype == np.int8:
                    out[name] = a.astype(want)
                elif want != a.dtype:
                    raise RunFileError(f"run file '{path}': checkpoint array '{name}' is "
                                       f"stored as {a.dtype}, its numpy_dtype attribute "
                                       f"says {want}: damaged")
                else:
                    out[name] = a
            scalars = {"step": step, "time": float(sg["time"][()]), "dt": float(sg["dt"][()]),
                       "frame_index": int(sg["frame_index"][()]),
                       "seed": int(as_scalar(f.attrs.get("seed", -1)))}
            sg["step"].refresh()
            if int(sg["step"][()]) == step:       # the slot was not rewritten while we read
                out["scalars"] = scalars
                return out
        _time.sleep(0.01)
    else:
        raise RunFileError(f"the checkpoint of run file '{path}' kept changing while it was "
                           "read")
    raise RunFileError(f"run file '{path}' holds no complete checkpoint (none was written)")
