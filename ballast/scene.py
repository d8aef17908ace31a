"""`Scene`: the validated description of what is simulated.

A scene holds materials, spheres, walls (infinite planes and rigid triangle meshes, each with a
prescribed motion), gravity and the contact law. It is plain data: `ballast.Simulation` turns it
into state arrays for the compiled core. Each ``add_*`` returns the new item's index.

Example
-------
>>> import ballast
>>> scene = ballast.Scene(gravity=(0, 0, -9.81))
>>> scene.add_material("granite", density=2700.0, youngs_modulus=1e9, restitution=0.5)
0
>>> scene.add_sphere(center=(0, 0, 0.1), radius=0.02, material="granite")
0
>>> scene.add_plane(point=(0, 0, 0), normal=(0, 0, 1), material="granite", name="floor")
0
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .materials import MAGNITUDES, Material, _finite, _magnitude

#: contact law names; their codes are the core's (`ballast._core.CONTACT_LAWS`)
CONTACT_LAWS = ("linear", "hertz")
#: gravity of a scene that names none [m/s^2] (standard gravity, rounded as the legacy files give
#: it), -z being down
STANDARD_GRAVITY = (0.0, 0.0, -9.81)


def _motion_code(name):
    """The core's code of a motion type (`ballast._core.MOTIONS`); imported when asked, so
    scenes are made and checked without the compiled core."""
    from . import _core
    return _core.MOTIONS[name]


def _motion_params(*values):
    """A motion's parameters in the core's record (`ballast._core.MOTION_NPAR` numbers, the
    rest zero)."""
    from . import _core
    p = np.zeros(_core.MOTION_NPAR)
    p[:len(values)] = values
    return p


# ----------------------------------------------------------------------------------- motions
@dataclass(frozen=True)
class Fixed:
    """A wall that does not move."""

    @property
    def kind(self):
        return _motion_code("fixed")

    def params(self):
        return _motion_params()

    def to_dict(self):
        return {"type": "fixed"}


@dataclass(frozen=True)
class ConstantVelocity:
    """Translation at a constant velocity [m/s]: ``x(t) = x0 + v t``."""

    velocity: tuple

    @property
    def kind(self):
        return _motion_code("velocity")

    def __post_init__(self):
        object.__setattr__(self, "velocity", _vec3(self.velocity, "motion.velocity",
                                                   kind="speed"))

    def params(self):
        return _motion_params(*self.velocity)       # offset at t = 0: zero

    def to_dict(self):
        return {"type": "velocity", "velocity": list(self.velocity)}


@dataclass(frozen=True)
class Sinusoid:
    """Oscillation ``x(t) = x0 + A sin(2 pi f t + phase)``.

    Parameters: amplitude (3,) [m], frequency [Hz], phase [rad].
    """

    amplitude: tuple
    frequency: float
    phase: float = 0.0

    @property
    def kind(self):
        return _motion_code("sinusoid")

    def __post_init__(self):
        object.__setattr__(self, "amplitude", _vec3(self.amplitude, "motion.amplitude",
                                                    kind="coordinate"))
        object.__setattr__(self, "frequency",
                           _finite(self.frequency, "motion.frequency", lo=0.0, lo_open=True,
                                   kind="frequency"))
        object.__setattr__(self, "phase", _finite(self.phase, "motion.phase"))

    def params(self):
        return _motion_params(*self.amplitude, 2 * math.pi * self.frequency, self.phase)

    def to_dict(self):
        return {"type": "sinusoid", "amplitude": list(self.amplitude),
                "frequency": self.frequency, "phase": self.phase}


def motion_from_dict(d, file=None, line=None):
    """Build a motion from its TOML table (``type`` = fixed, velocity or sinusoid)."""
    if d is None:
        return Fixed()
    if not isinstance(d, dict) or "type" not in d:
        raise InputError("expected a table with a 'type' (fixed, velocity, sinusoid)",
                         file, line, "motion")
    t = d["type"]
    extra = set(d) - {"type", "velocity", "amplitude", "frequency", "phase"}
    if extra:
        raise InputError(f"unknown motion key '{sorted(extra)[0]}'", file, line, "motion")
    try:
        if t == "fixed":
            return Fixed()
        if t == "velocity":
            return ConstantVelocity(d["velocity"])
        if t == "sinusoid":
            return Sinusoid(d["amplitude"], d["frequency"], d.get("phase", 0.0))
    except KeyError as exc:
        raise InputError(f"motion type '{t}' needs '{exc.args[0]}'", file, line, "motion") from None
    except InputError as exc:
        raise InputError(exc.reason, file, line, exc.field) from None
    raise InputError(f"unknown motion type {t!r} (expected fixed, velocity or sinusoid)",
                     file, line, "motion.type")


# ------------------------------------------------------------------------------------- walls
@dataclass
class Plane:
    """Infinite plane through ``point`` [m] with unit ``normal`` pointing into the domain."""

    point: np.ndarray
    normal: np.ndarray
    material: int
    motion: object = field(default_factory=Fixed)
    name: str = ""


@dataclass
class Mesh:
    """Rigid triangle mesh: ``vertices`` (V, 3) [m], ``triangles`` (T, 3) 0-based indices."""

    vertices: np.ndarray
    triangles: np.ndarray
    material: int
    motion: object = field(default_factory=Fixed)
    name: str = ""


def _vec3(v, fieldname, file=None, line=None, kind=None):
    """Three finite numbers, each of a plausible magnitude for ``kind`` (`MAGNITUDES`)."""
    try:
        a = np.asarray(v, dtype=float).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"expected 3 numbers, got {v!r}", file, line, fieldname) from None
    if a.shape != (3,):
        raise InputError(f"expected 3 numbers, got {a.size}", file, line, fieldname)
    if not np.all(np.isfinite(a)):
        raise InputError(f"expected finite numbers, got {a.tolist()}", file, line, fieldname)
    if kind is not None:
        for x in a:
            _magnitude(float(x), kind, fieldname, file, line)
    return tuple(float(x) for x in a)


def _check_magnitudes(arr, kind, what, first, rows=True):
    """Refuse the first row of ``arr`` with a value outside the magnitudes of ``kind``."""
    lo, hi = MAGNITUDES[kind]
    a = np.abs(arr)
    bad = (a > hi) | ((a != 0) & (a < lo))
    if rows and bad.ndim > 1:
        bad = bad.any(axis=1)
    k = np.flatnonzero(bad)
    if k.size:
        try:
            _magnitude(float(np.max(a[k[0]])) if rows and a.ndim > 1 else float(arr[k[0]]),
                       kind, what, None, None)
        except InputError as exc:
            raise InputError(f"sphere {first + int(k[0])}: {exc.reason}", None, None,
                             what) from None


def validate_mesh(vertices, triangles, file=None, name="mesh", line_of_triangle=None,
                  line_of_vertex=None):
    """Check a triangle mesh and return ``(vertices float64 (V,3), triangles int64 (T,3))``.

    Rejects non-finite coordinates, indices out of range and degenerate (zero-area) triangles,
    naming the file and line when ``line_of_*`` callables are given.
    """
    lt = line_of_triangle or (lambda k: None)
    lv = line_of_vertex or (lambda k: None)
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
        raise InputError("expected at least 3 vertices of 3 coordinates", file, None,
                         f"{name}.vertices")
    bad = np.flatnonzero(~np.all(np.isfinite(v), axis=1))
    if bad.size:
        raise InputError(f"vertex {bad[0] + 1} has a non-finite coordinate {v[bad[0]].tolist()}",
                         file, lv(bad[0]), f"{name}.vertices")
    far = np.flatnonzero(np.any(np.abs(v) > MAGNITUDES["coordinate"][1], axis=1))
    if far.size:
        raise InputError(f"vertex {far[0] + 1} at {v[far[0]].tolist()} is farther than "
                         f"{MAGNITUDES['coordinate'][1]:g} m from the origin (the range of a "
                         f"coordinate)", file, lv(far[0]), f"{name}.vertices")
    t = np.asarray(triangles)
    if t.ndim != 2 or t.shape[1] != 3 or len(t) < 1:
        raise InputError("expected at least one triangle of 3 vertex indices", file, None,
                         f"{name}.triangles")
    if not np.issubdtype(t.dtype, np.integer):
        if not np.all(np.isfinite(t)) or np.any(t != np.round(t)):
            raise InputError("triangle vertex indices must be integers", file, None,
                             f"{name}.triangles")
    t = t.astype(np.int64)
    bad = np.flatnonzero(np.any((t < 0) | (t >= len(v)), axis=1))
    if bad.size:
        raise InputError(f"triangle {bad[0] + 1} refers to a vertex outside 0..{len(v) - 1} "
                         f"(0-based): {t[bad[0]].tolist()}", file, lt(bad[0]), f"{name}.triangles")
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    scale = np.maximum.reduce([np.linalg.norm(b - a, axis=1), np.linalg.norm(c - a, axis=1),
                               np.linalg.norm(c - b, axis=1)])
    bad = np.flatnonzero(area2 <= 1e-12 * np.maximum(scale, 1e-300) ** 2)
    if bad.size:
        raise InputError(f"triangle {bad[0] + 1} is degenerate (zero area): vertices "
                         f"{t[bad[0]].tolist()}", file, lt(bad[0]), f"{name}.triangles")
    return v.copy(), t


# ------------------------------------------------------------------------------------- scene
_FIRST_CAPACITY = 16
_LENGTH, _COORD, _SPEED = (MAGNITUDES["length"], MAGNITUDES["coordinate"][1],
                           MAGNITUDES["speed"][1])


def _column(values, shape, name, first):
    """``values`` as a float array broadcast to ``shape`` (one row per sphere), or an
    `InputError` naming ``name``."""
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"sphere {first}: expected numbers for {name}, got {values!r}"[:300],
                         None, None, name) from None
    try:
        return np.broadcast_to(a, shape)
    except ValueError:
        raise InputError(f"expected {name} of shape {shape} (one per sphere), got shape "
                         f"{a.shape}", None, None, name) from None


def _empty_columns(capacity):
    """Uninitialised sphere columns for ``capacity`` spheres."""
    return dict(center=np.empty((capacity, 3)), radius=np.empty(capacity),
                material=np.empty(capacity, np.int32), velocity=np.empty((capacity, 3)),
                angular_velocity=np.empty((capacity, 3)), fixed=np.empty(capacity, bool))


class Scene:
    """Validated description of a simulation.

    Parameters
    ----------
    gravity : (3,) float
        Gravitational acceleration [m/s^2].
    contact_law : {"linear", "hertz"}
        Linear spring-dashpot (the manual's law) or Hertz-Mindlin (legacy ``TContact``).
    skin : float or None
        Verlet skin [m] of the neighbour search; None picks 10 % of the smallest diameter.
    """

    def __init__(self, gravity=STANDARD_GRAVITY, contact_law="linear", skin=None):
        self.gravity = _vec3(gravity, "gravity", kind="acceleration")
        if contact_law not in CONTACT_LAWS:
            raise InputError(f"expected one of {CONTACT_LAWS}, got {contact_law!r}", None, None,
                             "contact_law")
        self.contact_law = contact_law
        self.skin = None if skin is None else _finite(skin, "skin", lo=0.0, lo_open=True,
                                                      kind="length")
        self.materials: list[Material] = []
        self._mat_index: dict[str, int] = {}
        self.walls: list = []
        # sphere columns with spare capacity, doubled when full, so that appending one sphere
        # costs O(1) amortised; `spheres` hands out views of the first `_n` rows
        self._n = 0
        self._cols = _empty_columns(_FIRST_CAPACITY)
        #: number of times the sphere columns grew and rows they copied doing so (amortised
        #: O(1): at most about 2 copies per sphere)
        self.sphere_growths = 0
        self.sphere_rows_copied = 0
        #: clump templates (`ballast.ClumpTemplate`) and clumps (dicts), see `add_clump`
        self.templates: list = []
        self.clumps: list[dict] = []
        self._view = None
        #: run controls read from a scene file (steps, dt, output intervals, ...)
        self.run_settings: dict = {}
        #: legacy parameter-file keys kept as given, and those whose physics is not used yet
        self.legacy: dict = {}
        #: the parameter file the scene was read from (None otherwise), and the line of each key
        self.legacy_file = None
        self.legacy_lines: dict = {}
        self.unused_keys: list[str] = []
        from .bonds import BondTable
        #: bonds in the order added (docs/bonds.md)
        self.bonds = BondTable()
        self._agglomerate: dict[int, int] = {}   # sphere -> agglomerate id

    # ---- materials
    def add_material(self, name, density, youngs_modulus=None, normal_stiffness=None, **props):
        """Add a material (see `ballast.Material` for the properties and units); returns its index."""
        if name in self._mat_index:
            raise InputError(f"material '{name}' is defined twice", None, None, "name")
        m = Material.create(name, density=density, youngs_modulus=youngs_modulus,
                            normal_stiffness=normal_stiffness, **props)
        self._mat_index[name] = len(self.materials)
        self.materials.append(m)
        return len(self.materials) - 1

    def material_index(self, material):
        """Index of a material given by name or index."""
        if isinstance(material, (int, np.integer)) and 0 <= material < len(self.materials):
            return int(material)
        if isinstance(material, str) and material in self._mat_index:
            return self._mat_index[material]
        raise InputError(f"unknown material {material!r} (defined: "
                         f"{', '.join(self._mat_index) or 'none'})", None, None, "material")

    # ---- spheres
    def add_sphere(self, center, radius, material, velocity=(0, 0, 0),
                   angular_velocity=(0, 0, 0), fixed=False):
        """Add one sphere: center [m], radius [m], velocity [m/s], angular_velocity [rad/s].

        ``fixed=True`` holds it in place (all six degrees of freedom). Returns its index.
        """
        # plain Python for the common valid case: numpy's per-call overhead on 3-vectors is
        # what made a loop of single calls slow; anything unusual takes the checked path
        try:
            c, v, w = (tuple(float(x) for x in a) for a in (center, velocity, angular_velocity))
            r = float(radius)
            ok = (len(c) == len(v) == len(w) == 3 and _LENGTH[0] <= r <= _LENGTH[1]
                  and all(abs(x) <= _COORD for x in c) and all(abs(x) <= _SPEED for x in v + w)
                  and isinstance(fixed, (bool, np.bool_)))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            return int(self.add_spheres([center], [radius], material, [velocity],
                                        [angular_velocity], fixed)[0])
        mi = self.material_index(material)
        k = self._n
        self._store(k, 1, c, r, mi, v, w, fixed)
        return k

    def add_spheres(self, centers, radii, material, velocities=None, angular_velocities=None,
                    fixed=False):
        """Add many spheres of one material at once; returns their indices (array).

        centers (N, 3) [m]; radii scalar or (N,) [m]; velocities (N, 3) [m/s];
        angular_velocities (N, 3) [rad/s]; fixed bool or (N,) bool.
        """
        mi = self.material_index(material)
        try:
            c = np.asarray(centers, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise InputError(f"sphere {self.n_spheres}: expected centers of 3 numbers [m], "
                             f"got {centers!r}"[:300], None, None, "center") from None
        if c.size % 3 or c.size == 0 and np.ndim(centers) != 2:
            raise InputError(f"sphere {self.n_spheres}: expected centers of 3 coordinates [m], "
                             f"got an array of shape {c.shape}", None, None, "center")
        c = c.reshape(-1, 3)
        n = len(c)
        r = _column(radii, (n,), "radius", self.n_spheres)
        v = np.zeros((n, 3)) if velocities is None else _column(velocities, (n, 3), "velocity",
                                                                self.n_spheres)
        w = np.zeros((n, 3)) if angular_velocities is None else _column(
            angular_velocities, (n, 3), "angular_velocity", self.n_spheres)
        fa = np.asarray(fixed)
        if fa.dtype != bool:
            raise InputError(f"sphere {self.n_spheres}: fixed must be true or false, got "
                             f"{fixed!r}"[:200], None, None, "fixed")
        try:
            fx = np.broadcast_to(fa, (n,))
        except ValueError:
            raise InputError(f"expected {n} values of fixed (one per sphere), got shape "
                             f"{fa.shape}", None, None, "fixed") from None
        for name, arr in (("center", c), ("velocity", v), ("angular_velocity", w)):
            bad = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
            if bad.size:
                raise InputError(f"sphere {self.n_spheres + bad[0]}: non-finite {name} "
                                 f"{arr[bad[0]].tolist()}", None, None, name)
        bad = np.flatnonzero(~(np.isfinite(r) & (r > 0)))
        if bad.size:
            raise InputError(f"sphere {self.n_spheres + bad[0]}: radius must be a positive "
                             f"finite length [m], got {r[bad[0]]!r}", None, None, "radius")
        _check_magnitudes(r, "length", "radius", self.n_spheres, rows=False)
        _check_magnitudes(c, "coordinate", "center", self.n_spheres)
        _check_magnitudes(v, "speed", "velocity", self.n_spheres)
        _check_magnitudes(w, "speed", "angular_velocity", self.n_spheres)
        start = self._n
        self._store(slice(start, start + n), n, c, r, mi, v, w, fx)
        return np.arange(start, start + n)

    def _store(self, at, n, center, radius, material, velocity, angular_velocity, fixed):
        """Write validated sphere values at row ``at`` (an index or a slice of ``n`` rows at
        the end of the columns), growing them first."""
        self._reserve(self._n + n)
        cols = self._cols
        cols["center"][at] = center
        cols["radius"][at] = radius
        cols["material"][at] = material
        cols["velocity"][at] = velocity
        cols["angular_velocity"][at] = angular_velocity
        cols["fixed"][at] = fixed
        self._n += n
        self._view = None

    def _reserve(self, n):
        """Make room for ``n`` spheres, at least doubling the capacity when it grows."""
        cap = len(self._cols["radius"])
        if n <= cap:
            return
        new = _empty_columns(max(n, 2 * cap))
        for key, a in self._cols.items():
            new[key][:self._n] = a[:self._n]
        self._cols = new
        self.sphere_growths += 1
        self.sphere_rows_copied += self._n

    @property
    def n_spheres(self):
        return self._n

    @property
    def spheres(self):
        """Dict of sphere arrays (views, no copy; read them, do not write): center (N, 3) [m],
        radius (N,) [m], material (N,) index, velocity (N, 3) [m/s], angular_velocity (N, 3)
        [rad/s], fixed (N,) bool."""
        if self._view is None:
            self._view = {k: a[:self._n] for k, a in self._cols.items()}
        return self._view

    def __getstate__(self):
        # copies and pickles carry the spheres, not the spare capacity
        state = dict(self.__dict__)
        state["_cols"] = {k: a[:self._n].copy() for k, a in self._cols.items()}
        state["_view"] = None
        return state

    # ---- bonds and agglomerates
    def add_bond(self, i, j, model="parallel", radius_multiplier=1.0, normal_stiffness=None,
                 shear_stiffness=None, tensile_strength=None, shear_strength=None,
                 bond_modulus=None, kn_over_ks=None):
        """Bond spheres ``i`` and ``j``; returns the bond index.

        ``model="parallel"``: stiffnesses per area [Pa/m] (default ``bond_modulus/(Ri+Rj)``
        with ``bond_modulus`` [Pa] defaulting to sphere i's Young's modulus, and
        ``shear = normal/kn_over_ks``, ``kn_over_ks`` = 2.5), strengths [Pa].
        ``model="contact"``: stiffnesses [N/m] (default the contact law's ``Kn`` and
        ``rns Kn``), strengths as forces [N], replacing the pair's contact law while intact.
        ``model="cohesive"``: as ``"parallel"`` in every formula and unit, but replacing the
        pair's contact law while intact (one interaction per pair, YADE's cohesive law).
        ``inf`` makes a strength unbreakable.
        Bond radius ``Rb = radius_multiplier min(Ri, Rj)`` [m].
        """
        from .bonds import resolve_bond
        row = resolve_bond(self, i, j, model, radius_multiplier, normal_stiffness,
                           shear_stiffness, tensile_strength, shear_strength, bond_modulus,
                           kn_over_ks)
        key = (min(row[0], row[1]), max(row[0], row[1]))
        if not hasattr(self, "_bond_keys") or len(self._bond_keys) != len(self.bonds):
            c = self.bonds.cols
            self._bond_keys = {(min(a, b), max(a, b)) for a, b in zip(c["i"], c["j"])}
        if key in self._bond_keys:
            raise InputError(f"spheres {key[0]} and {key[1]} are already bonded", None, None,
                             "j")
        self._bond_keys.add(key)
        return self.bonds.add(*row)

    @property
    def n_bonds(self):
        return len(self.bonds)

    def set_agglomerate(self, spheres, agglomerate_id):
        """Mark spheres as members of the agglomerate (bonded stone) ``agglomerate_id`` >= 0."""
        a = int(agglomerate_id)
        if a < 0:
            raise InputError(f"expected an agglomerate id >= 0, got {agglomerate_id!r}", None,
                             None, "agglomerate")
        for k in np.atleast_1d(spheres):
            self._agglomerate[int(k)] = a

    @property
    def agglomerate(self):
        """(N,) agglomerate id of each sphere, -1 for none."""
        out = np.full(self.n_spheres, -1, np.int64)
        for k, a in self._agglomerate.items():
            out[k] = a
        return out

    @property
    def n_agglomerates(self):
        return len(set(self._agglomerate.values()))
    # ---- clumps
    def add_template(self, template):
        """Register a `ballast.ClumpTemplate` (done by `add_clump`); returns its index."""
        for k, t in enumerate(self.templates):
            if t is template:
                return k
        from .clumps import ClumpTemplate
        if not isinstance(template, ClumpTemplate):
            raise InputError(f"expected a ballast.ClumpTemplate, got {type(template).__name__}",
                             None, None, "template")
        names = {t.name for t in self.templates}
        if template.name is None or template.name in names:
            base = template.name or "template"
            k = len(self.templates)
            while f"{base}{k}" in names:
                k += 1
            template.name = f"{base}{k}"
        self.templates.append(template)
        return len(self.templates) - 1

    def add_clump(self, template, center, orientation=(1, 0, 0, 0), material=None,
                  velocity=(0, 0, 0), angular_velocity=(0, 0, 0), fixed=False):
        """Add a rigid clump of a template's member spheres; returns its body index.

        ``center`` [m]: where the template's centroid (of the union, by grid integration)
        goes; ``orientation``: unit quaternion (w, x, y, z) turning the template's own frame
        (the one its centres are given in) into the global frame (normalised here);
        ``velocity`` [m/s] of the centroid, ``angular_velocity`` [rad/s] in the global frame;
        ``fixed=True`` holds the clump in place. Member spheres follow all free spheres in the
        simulation's sphere arrays, clump by clump, members in template order.
        """
        if material is None:
            raise InputError("a clump needs a material", None, None, "material")
        ti = template if isinstance(template, (int, np.integer)) else self.add_template(template)
        if not 0 <= ti < len(self.templates):
            raise InputError(f"unknown template index {ti}", None, None, "template")
        q = np.asarray(orientation, dtype=float).reshape(-1)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) == 0:
            raise InputError(f"expected a non-zero quaternion (w, x, y, z), got "
                             f"{np.asarray(orientation).tolist()}", None, None, "orientation")
        self.clumps.append(dict(template=int(ti), center=np.array(_vec3(center, "center",
                                                                        kind="coordinate")),
                                # a unit quaternion is kept bit for bit (scene round trips)
                                orientation=q if abs(q @ q - 1.0) < 4e-16 else
                                q / np.linalg.norm(q),
                                material=self.material_index(material),
                                velocity=np.array(_vec3(velocity, "velocity", kind="speed")),
                                angular_velocity=np.array(_vec3(angular_velocity,
                                                                "angular_velocity",
                                                                kind="speed")),
                                fixed=bool(fixed)))
        return len(self.clumps) - 1

    @property
    def n_clumps(self):
        return len(self.clumps)

    @property
    def n_members(self):
        """Number of member spheres of all clumps."""
        return sum(len(self.templates[c["template"]]) for c in self.clumps)

    # ---- walls
    def _wall_name(self, name, kind):
        name = name or f"{kind}{len(self.walls)}"
        if any(w.name == name for w in self.walls):
            raise InputError(f"wall name '{name}' is used twice", None, None, "name")
        return name

    def add_plane(self, point, normal, material, motion=None, name=None):
        """Add an infinite plane through point [m] with normal pointing into the domain.

        ``motion``: `Fixed` (default), `ConstantVelocity` or `Sinusoid`. Returns the wall index.
        """
        p = np.array(_vec3(point, "point", kind="coordinate"))
        nrm = np.array(_vec3(normal, "normal"))
        ln = np.linalg.norm(nrm)
        if ln == 0:
            raise InputError("the plane normal must not be zero", None, None, "normal")
        self.walls.append(Plane(p, nrm / ln, self.material_index(material), motion or Fixed(),
                                self._wall_name(name, "plane")))
        return len(self.walls) - 1

    def add_mesh(self, vertices, triangles, material, name=None, motion=None):
        """Add a rigid triangle mesh: vertices (V, 3) [m], triangles (T, 3) 0-based.

        Returns the wall index.
        """
        v, t = validate_mesh(vertices, triangles, name=name or "mesh")
        self.walls.append(Mesh(v, t, self.material_index(material), motion or Fixed(),
                               self._wall_name(name, "mesh")))
        return len(self.walls) - 1

    def wall_index(self, name):
        for k, w in enumerate(self.walls):
            if w.name == name:
                return k
        raise KeyError(f"no wall named {name!r} (walls: {[w.name for w in self.walls]})")

    # ---- files
    @classmethod
    def from_toml(cls, path):
        """Read a scene TOML file (format: docs/scene-format.md)."""
        from .inputs.scene_toml import read_scene_toml
        return read_scene_toml(path)

    @classmethod
    def from_toml_string(cls, text, source="<string>", base_dir="."):
        from .inputs.scene_toml import read_scene_toml_string
        return read_scene_toml_string(text, source=source, base_dir=base_dir)

    @classmethod
    def from_legacy(cls, parameter_file, structure_file=None):
        """Build a scene from a BallastDEM 1.0 parameter file (and optional structure file)."""
        from .inputs.legacy import scene_from_legacy
        return scene_from_legacy(parameter_file, structure_file)

    def to_dict(self):
        """Plain-data form that `to_toml` writes and the TOML reader reads back."""
        d = {"scene": {"gravity": list(self.gravity), "contact_law": self.contact_law}}
        if self.skin is not None:
            d["scene"]["skin"] = self.skin
        d["materials"] = {m.name: m.to_dict() for m in self.materials}
        s = self.spheres
        blocks = []
        for mi in np.unique(s["material"]):
            sel = s["material"] == mi
            b = {"material": self.materials[mi].name, "center": s["center"][sel].tolist(),
                 "radius": s["radius"][sel].tolist()}
            if np.any(s["velocity"][sel]):
                b["velocity"] = s["velocity"][sel].tolist()
            if np.any(s["angular_velocity"][sel]):
                b["angular_velocity"] = s["angular_velocity"][sel].tolist()
            if np.any(s["fixed"][sel]):
                b["fixed"] = s["fixed"][sel].tolist()
            blocks.append(b)
        if len(np.unique(s["material"])) > 1 and np.any(np.diff(s["material"]) < 0):
            # spheres of several materials interleaved: keep the order with an explicit table
            blocks = [{"material": [self.materials[m].name for m in s["material"]],
                       "center": s["center"].tolist(), "radius": s["radius"].tolist(),
                       "velocity": s["velocity"].tolist(),
                       "angular_velocity": s["angular_velocity"].tolist(),
                       "fixed": s["fixed"].tolist()}]
        if blocks:
            d["spheres"] = blocks
        walls = []
        for w in self.walls:
            base = {"name": w.name, "material": self.materials[w.material].name,
                    "motion": w.motion.to_dict()}
            if isinstance(w, Plane):
                walls.append({"type": "plane", **base, "point": w.point.tolist(),
                              "normal": w.normal.tolist()})
            else:
                walls.append({"type": "mesh", **base, "vertices": w.vertices.tolist(),
                              "triangles": w.triangles.tolist()})
        if walls:
            d["walls"] = walls
        if len(self.bonds):
            d["bonds"] = self.bonds.to_dict()
        if self._agglomerate:
            d["agglomerates"] = {"of": self.agglomerate.tolist()}
        if self.clumps:
            from .inputs.clumps_toml import clumps_to_dict
            d.update(clumps_to_dict(self))
        if self.run_settings:
            d["run"] = dict(self.run_settings)
        if self.legacy:
            d["legacy"] = dict(self.legacy)
        return d

    def to_toml(self):
        """The scene as TOML text (stored in every run file, read back by `from_toml_string`)."""
        import tomli_w
        return tomli_w.dumps(self.to_dict())

    def __repr__(self):
        return (f"Scene({self.n_spheres} spheres, {self.n_clumps} clumps, "
                f"{len(self.bonds)} bonds, {len(self.materials)} materials, "
                f"{len(self.walls)} walls, law={self.contact_law})")


#: up to this many spheres `initial_overlaps` tests all pairs (n^2/2 distances)
_BRUTE_FORCE = 400
#: two centres closer than this fraction of the sum of their radii coincide: the contact
#: normal (the unit vector between them) is 0/0 there
COINCIDENT = 1e-9


def initial_overlaps(scene, max_overlap=0.3):
    """Pairs of free spheres that start coincident or overlapping deeply, as an array of
    rows ``(i, j)`` (sphere indices, i < j), and their overlaps ``delta`` [m].

    "Deeply" is the stability check's own measure: an overlap beyond ``max_overlap`` times
    the smaller radius (`Simulation`'s ``max_overlap``, default 0.3) is what the step loop
    refuses as unstable, so such a start cannot run; it would also put a force ``Kn delta``
    on the pair that launches it far faster than the impact velocity the time step was
    chosen for. Pairs of two fixed spheres (a wall built of spheres), bonded pairs and pairs
    of one agglomerate are left out: they never move apart by contact. Found with a k-d tree
    (scipy.spatial.cKDTree) in O(N log N), or among all pairs for a few spheres."""
    s = scene.spheres
    n = scene.n_spheres
    empty = np.zeros((0, 2), np.int64), np.zeros(0)
    if n < 2:
        return empty
    c, r = s["center"], s["radius"]
    if n <= _BRUTE_FORCE:
        # all pairs: for a few spheres cheaper than importing scipy.spatial (about 1 s)
        i, j = np.triu_indices(n, 1)
        pairs = np.stack([i, j], axis=1)[np.linalg.norm(c[i] - c[j], axis=1)
                                          <= 2.0 * float(r.max())]
    else:
        from scipy.spatial import cKDTree
        pairs = cKDTree(c).query_pairs(2.0 * float(r.max()), output_type="ndarray")
    if not len(pairs):
        return empty
    i, j = pairs[:, 0], pairs[:, 1]
    d = np.linalg.norm(c[i] - c[j], axis=1)
    delta = r[i] + r[j] - d
    deep = (delta > max_overlap * np.minimum(r[i], r[j])) | (d <= COINCIDENT * (r[i] + r[j]))
    deep &= ~(s["fixed"][i] & s["fixed"][j])
    if deep.any() and scene._agglomerate:
        ag = scene.agglomerate
        deep &= ~((ag[i] >= 0) & (ag[i] == ag[j]))
    if deep.any() and len(scene.bonds):
        bonded = {(min(a, b), max(a, b)) for a, b in zip(scene.bonds.cols["i"],
                                                         scene.bonds.cols["j"])}
        deep &= np.array([(int(a), int(b)) not in bonded for a, b in zip(i, j)])
    keep = np.flatnonzero(deep)
    order = np.lexsort((j[keep], i[keep]))
    keep = keep[order]
    return pairs[keep].astype(np.int64), delta[keep]


def check_initial_overlaps(scene, max_overlap=0.3):
    """Refuse a scene whose free spheres start coincident or overlapping deeply (see
    `initial_overlaps`), naming the first pairs by index."""
    pairs, delta = initial_overlaps(scene, max_overlap)
    if not len(pairs):
        return
    r = scene.spheres["radius"]
    shown = []
    for (a, b), dl in zip(pairs[:5], delta[:5]):
        rr = min(r[a], r[b])
        what = ("coincide" if dl >= r[a] + r[b] - COINCIDENT * (r[a] + r[b])
                else f"overlap by {dl:.3g} m = {dl / rr:.2f} of the smaller radius")
        shown.append(f"spheres {a} and {b} {what}")
    more = f" (and {len(pairs) - 5} more pairs)" if len(pairs) > 5 else ""
    raise InputError(f"{'; '.join(shown)}{more}: initial overlaps beyond max_overlap = "
                     f"{max_overlap:g} of the smaller radius cannot start a run (the "
                     f"stability check refuses them, and the contact force would launch the "
                     f"pair); move the spheres apart", None, None, "center")
