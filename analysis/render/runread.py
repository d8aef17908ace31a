"""What the renderer reads from a run file (schema ``ballastdem-run`` v1, docs/run-file.md).

Reads with h5py in SWMR mode, so the same code reads a closed run, a run being written and a
crashed writer's run. Only complete frames (``time`` written) are seen. Walls come from the
scene TOML text stored in the file (plane point and normal, mesh vertices and triangles) and
are moved by ``wall_position(frame) - reference`` (reference: plane point, mesh vertex mean).

>>> run = RunData("run.h5")                 # doctest: +SKIP
>>> fr = run.frame(-1); fr.position.shape   # doctest: +SKIP
(1000, 3)
"""
from __future__ import annotations

import json
import os
import time
import tomllib
from dataclasses import dataclass

import numpy as np

from ballast.runfile import (CYCLIC_TEST, READ_KWARGS, SCHEMA, UNLIMITED,  # noqa: F401
                             RunFileError, along, as_scalar, as_str, complete_counts, open_h5,
                             superblock_flags, write_state)
from ..io import _parse_scene
from ..walls import Wall, walls_from_scene  # noqa: F401  (Wall: the renderer's walls)

#: the renderer's name for `ballast.runfile.RunFileError` (a missing, truncated or foreign file)
RunReadError = RunFileError


def _scalar(v):
    v = as_scalar(v)
    return v.decode() if isinstance(v, bytes) else v


@dataclass
class Frame:
    """One complete frame: arrays in SI units."""

    index: int
    time: float
    step: int
    position: np.ndarray          # (N, 3) [m]
    velocity: np.ndarray          # (N, 3) [m/s]
    wall_position: np.ndarray     # (W, 3) [m]
    bond_intact: np.ndarray       # (n_bonds,) bool
    orientation: np.ndarray       # (B, 4) w, x, y, z
    contacts: dict                # i, j, normal_force (C, 3), point (C, 3), bonded


class RunData:
    """A run file opened for drawing (h5py, SWMR read). Use as a context manager or `close()`."""

    def __init__(self, path):
        self.path = os.fspath(path)
        # the analysis package's checks: missing, truncated, foreign file, schema version
        self.f = open_h5(self.path)
        a = self.f.attrs
        self.writer_pid = int(_scalar(a.get("writer_pid", -1)))
        self.writer_host = str(_scalar(a.get("writer_host", "")))
        self.radius = self.f["radius"][...].astype(float)
        self.body_of = self.f["body_of"][...] if "body_of" in self.f else \
            np.full(len(self.radius), -1)
        self.agglomerate_of = self.f["agglomerate_of"][...] if "agglomerate_of" in self.f \
            else np.full(len(self.radius), -1)
        self.bond_pairs = self._bond_pairs()
        self.walls = self._walls()
        self.has_contacts = "contacts" in self.f and \
            int(_scalar(self.f["contacts"].attrs.get("recorded", 1))) == 1

    # ------------------------------------------------------------------ static information
    def _scene(self):
        text = _scalar(self.f.attrs.get("scene", ""))
        try:
            # the scene's [[spheres]] tables are left out: the file's arrays hold them
            return _parse_scene(text, False) if text else {}
        except tomllib.TOMLDecodeError as exc:
            raise RunReadError(f"'{self.path}': root attribute 'scene' is not TOML: {exc}") \
                from None

    def _bond_pairs(self):
        """(n_bonds, 2) sphere indices of the bonds (``bond_i``, ``bond_j``)."""
        return np.stack([self.f["bond_i"][...], self.f["bond_j"][...]], 1).astype(np.int64)

    def _walls(self):
        names = [str(_scalar(v)) for v in self.f["wall_name"][...]] if "wall_name" in self.f \
            else []
        return walls_from_scene(self._scene(), names)

    @property
    def n_spheres(self):
        return len(self.radius)

    def cyclic_test(self):
        """The cyclic test's description (root attribute ``cyclic_test``, JSON: ``t0`` [s],
        the start of the load cycles, ``frequency`` [Hz], ``cycles``...) or None."""
        if CYCLIC_TEST not in self.f.attrs:
            return None
        return json.loads(as_str(self.f.attrs[CYCLIC_TEST]))

    def load_frequency(self):
        """Frequency [Hz] of the cyclic load: the cyclic test's (root attribute
        ``cyclic_test``, key ``frequency``), else that of a sinusoidal wall motion; None."""
        info = self.cyclic_test()
        if info and info.get("frequency"):
            return float(info["frequency"])
        freqs = [w.frequency for w in self.walls if w.frequency]
        return freqs[0] if freqs else None

    # ------------------------------------------------------------------------------- frames
    def refresh(self):
        """See frames written since the file was opened (SWMR): every variable along an
        unlimited dimension (the complete count reads all their lengths)."""
        for dim in UNLIMITED:
            for name, _ in along(dim):
                if name in self.f:
                    self.f[name].refresh()

    def n_frames(self):
        """Number of complete frames (`ballast.runfile.complete_counts`)."""
        return complete_counts(self.f)["frame"]

    def times(self):
        return self.f["time"][: self.n_frames()].astype(float)

    def _index(self, k):
        n = self.n_frames()
        if n == 0:
            raise RunReadError(f"'{self.path}' holds no complete frame yet")
        kk = k + n if k < 0 else k
        if not 0 <= kk < n:
            raise IndexError(f"frame {k} is out of range: '{self.path}' has {n} complete "
                             f"frames (0 .. {n - 1}, or -1 .. -{n})")
        return kk

    def speeds(self, k):
        return np.linalg.norm(self.f["velocity"][self._index(k)], axis=1)

    def frame(self, k):
        """Frame ``k`` (negative counts from the end) as a `Frame`."""
        k = self._index(k)
        f = self.f
        pos = f["position"][k].astype(float)
        vel = f["velocity"][k].astype(float)
        nw = f["wall_position"].shape[1] if "wall_position" in f else 0
        wp = f["wall_position"][k].astype(float) if nw else np.zeros((0, 3))
        nb = f["bond_intact"].shape[1] if "bond_intact" in f else 0
        bi = f["bond_intact"][k].astype(bool) if nb else np.zeros(0, bool)
        nq = f["orientation"].shape[1] if "orientation" in f else 0
        q = f["orientation"][k].astype(float) if nq else np.zeros((0, 4))
        con = {"i": np.zeros(0, np.int64), "j": np.zeros(0, np.int64),
               "normal_force": np.zeros((0, 3)), "point": np.zeros((0, 3)),
               "bonded": np.zeros(0, bool)}
        if self.has_contacts:
            g = f["contacts"]
            s, c = int(g["frame_start"][k]), int(g["frame_count"][k])
            if c:
                sl = slice(s, s + c)
                con = {"i": g["i"][sl], "j": g["j"][sl],
                       "normal_force": g["normal_force"][sl].astype(float),
                       "point": g["point"][sl].astype(float),
                       "bonded": g["bonded"][sl].astype(bool)}
        return Frame(k, float(f["time"][k]), int(f["step"][k]), pos, vel, wp, bi, q, con)

    def state(self):
        """``"closed"``, ``"open"`` (a writer is running) or ``"crashed"`` (flag set, writer
        gone), see `ballast.runfile.write_state`."""
        return write_state(self.path, self.f)[0]

    def close(self):
        self.f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _other_schema(path):
    """A message when ``path`` is readable HDF5 that will never be a run file this reader
    reads (another ``schema``, or a ``schema_version`` it does not know), else None: waiting
    for such a file would not end."""
    import h5py
    from ballast.runfile import SCHEMA_VERSIONS
    try:
        with h5py.File(path, "r") as f:
            if "schema" not in f.attrs:
                return None          # a writer may not have written its attributes yet
            schema = as_str(f.attrs["schema"])
            version = int(as_scalar(f.attrs.get("schema_version", -1)))
    except Exception:                # locked, being created, not HDF5 (yet): keep waiting
        return None
    if schema != SCHEMA:
        return f"'{path}' is not a {SCHEMA} run file (schema '{schema}')"
    if version not in SCHEMA_VERSIONS:
        return f"'{path}' has {SCHEMA} schema_version {version}, which this reader does not know"
    return None


def open_when_ready(path, poll=0.5, timeout=None):
    """`RunData` of a run file that a writer may still be creating: retried every ``poll`` [s]
    while it cannot be opened (missing, not yet renamed into place, locked by the process
    creating it -- HDF5's "unable to lock file" -- or not yet holding a complete header),
    for at most ``timeout`` [s] (None: until it opens). A readable file of another schema or
    schema version is an error at once, as it would never open.

    Raises `RunReadError` naming the path, how long it waited and the last reason.

    >>> run = open_when_ready("live.h5", poll=0.2, timeout=30)     # doctest: +SKIP
    """
    path = os.fspath(path)
    t0 = time.monotonic()
    while True:
        try:
            return RunData(path)
        except (RunFileError, OSError, KeyError) as exc:
            last = exc
        other = _other_schema(path) if os.path.isfile(path) else None
        if other is not None:
            raise RunReadError(other)
        waited = time.monotonic() - t0
        if timeout is not None and waited >= timeout:
            raise RunReadError(f"'{path}' could not be opened within {timeout:g} s of "
                               f"waiting: {last}") from None
        time.sleep(poll if timeout is None else max(0.0, min(poll, timeout - waited)))


def data_format(dimension=3):
    """A description of the data the renderer reads, for 2D or 3D runs (option 14).

    >>> print(data_format(2).splitlines()[0])
    BallastDEM run file (HDF5, schema ballastdem-run v1), 2D data:
    """
    dim = int(dimension)
    if dim not in (2, 3):
        raise ValueError(f"dimension: expected 2 or 3, got {dimension!r}")
    flat = ("2D data: all sphere centres lie in one plane normal to an axis (the third "
            "coordinate is the same for every sphere); they are drawn as discs seen along "
            "that axis with parallel projection.\n") if dim == 2 else ""
    return (f"BallastDEM run file (HDF5, schema ballastdem-run v1), {dim}D data:\n" + flat +
            "  radius(sphere)                      sphere radius [m]\n"
            "  position(frame, sphere, xyz)        sphere centres [m]\n"
            "  velocity(frame, sphere, xyz)        sphere velocities [m/s] (colour by speed)\n"
            "  time(frame), step(frame)            simulated time [s] and step of each frame\n"
            "  body_of(sphere)                     clump of each sphere (-1: free)\n"
            "  agglomerate_of(sphere)              bonded agglomerate (-1: none)\n"
            "  bond_intact(frame, bond)            intact bonds (distinct blocks)\n"
            "  orientation(frame, body, quat)      clump orientation (members are drawn at "
            "their positions)\n"
            "  wall_position(frame, wall, xyz)     wall reference point [m]; geometry from the "
            "scene TOML (root attribute 'scene')\n"
            "  contacts/frame_start, frame_count   ragged index of each frame's contacts\n"
            "  contacts/i, j, normal_force [N]     contact pairs and forces (force chains)\n"
            "  contacts/bonded                     bonded contacts (distinct blocks)\n"
            "Full schema: docs/run-file.md. Only complete frames are drawn (time not NaN).")
