"""The schema ``ballastdem-run`` version 1: variables, dimensions, attributes (tables).

The written specification is ``docs/run-file.md``; these tables are its machine-readable form.
`ballast.RunWriter` creates a file from them and every reader (`ballast.runfile`, `analysis`,
`analysis.render`) reads by them. Nothing here imports the solver or xarray.
"""
from __future__ import annotations

from dataclasses import dataclass

SCHEMA = "ballastdem-run"
SCHEMA_VERSION = 1
#: schema versions the readers understand
SCHEMA_VERSIONS = (1,)

#: keyword arguments for ``h5py.File`` (and xarray's ``driver_kwds``) that every reader uses
READ_KWARGS = {"swmr": True, "libver": "latest"}
#: the checksum filter of every dataset written with data (HDF5 Fletcher32, one per chunk):
#: a reader then reports a damaged chunk instead of returning it (needs chunked storage)
CHECKSUM = {"fletcher32": True}
#: the format the writer creates: v110 supports SWMR and is read by HDF5 1.10 tools
#: (``"latest"`` would mean the HDF5 2.0 format with the bundled library)
WRITE_LIBVER = ("v110", "v110")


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


#: the unlimited dimensions: name -> the group whose ``time`` says which entries are complete
#: (``contact`` has no time: its complete rows are those of the complete frames)
UNLIMITED = {"frame": "/", "contact": "contacts", "sample": "history", "event": "events"}


def key(group, v):
    """The HDF5 path of variable ``v`` of ``group`` (relative to the root)."""
    return v.name if group == "/" else f"{group}/{v.name}"


def along(dim):
    """``(path, axis)`` of every schema variable along the unlimited dimension ``dim``."""
    return [(key(group, v), v.dims.index(dim)) for group, variables in GROUPS.items()
            for v in variables if dim in v.dims]


def create_variable(group, v, data=None, **kw):
    """Create schema variable ``v`` in an h5netcdf group, with its ``units``, ``long_name``
    and fill value; ``kw`` (chunks, compression) go to ``create_variable``."""
    import h5py
    if v.fill is not None:
        kw["fillvalue"] = v.fill
    dtype = h5py.string_dtype() if v.dtype == "str" else v.dtype
    var = group.create_variable(v.name, v.dims, dtype, data=data, **kw)
    var.attrs["units"] = v.units
    var.attrs["long_name"] = v.long_name
    return var


# ------------------------------------------------------------------ test-description attributes
@dataclass(frozen=True)
class Key:
    """One key of a test-description attribute: name, units, meaning, and whether every
    file with the attribute has it."""

    name: str
    units: str
    meaning: str
    required: bool = True


@dataclass(frozen=True)
class TestAttribute:
    """A root attribute that a scene writes after its run: a JSON object with these keys."""

    name: str
    writer: str
    meaning: str
    keys: tuple

    __test__ = False         # not a pytest test class, whatever its name

    def key_names(self):
        return [k.name for k in self.keys]


#: name of the cyclic box test's attribute (`ballast.scenes.cyclic_box`)
CYCLIC_TEST = "cyclic_test"
#: name of the crushing test's attribute (`ballast.scenes.crushing`)
CRUSHING_TEST = "crushing_test"
#: name of the cyclic triaxial test's attribute (`ballast.scenes.triaxial`)
TRIAXIAL_TEST = "triaxial_test"

_SAND = "added by `ballast.scenes.sand.vci_series` (fouled beds)"
TEST_ATTRIBUTES = {
    CYCLIC_TEST: TestAttribute(
        CYCLIC_TEST, "ballast.scenes.cyclic_box.CyclicBox.run",
        "a sleeper on a ballast box driven by a force servo through a load program",
        (Key("sleeper_wall", "1", "name of the sleeper wall (wall_name)"),
         Key("program", "1", "the load program: {type: sinusoid, mean [N], amplitude [N], "
             "frequency [Hz]} or {type: train, peak [N], base [N], speed [m/s], car_length "
             "[m], axles [m], influence_length [m]}"),
         Key("frequency", "Hz", "load cycles per second (1 / period)"),
         Key("t0", "s", "simulated time at which the program started (sleeper seated)"),
         Key("cycles", "1", "load cycles run after t0"),
         Key("sleeper_area", "m^2", "sleeper footprint, width x length"),
         Key("sleeper_width", "m", "sleeper size along x"),
         Key("sleeper_length", "m", "sleeper size along y"),
         Key("bed_depth", "m", "bed depth under the sleeper: sleeper bottom - box floor"),
         Key("kn", "N/m", "normal stiffness of a sphere-sleeper contact (the servo's scale)"),
         Key("servo", "1", "servo settings: every [steps], alpha [1], v_max [m/s], "
             "layers [1], cn [N s/m], incremental, v_seat [m/s] (seating cap), capped [1] "
             "(updates after t0 at the cap)"),
         Key("porosity", "1", "porosity of the packed specimen"),
         Key("n_spheres", "1", "spheres of the specimen"),
         Key("dt", "s", "time step"),
         Key("sand_on_top", "m", "height of sand above the highest stone under the sleeper "
             "(0: clean bed)"),
         Key("vci_target", "%", "void contaminant index aimed at; " + _SAND, False),
         Key("vci", "%", "void contaminant index of the sand placed; " + _SAND, False),
         Key("vci_in_bed", "%", "VCI of the sand that ended inside the bed; " + _SAND, False),
         Key("fi", "%", "fouling index (percent passing 4.75 mm + 0.075 mm); " + _SAND, False),
         Key("n_sand", "1", "sand spheres; " + _SAND, False),
         Key("fouling", "1", "'explicit' (sand spheres) or 'implicit' (contact properties); "
             + _SAND, False),
         Key("friction", "1", "sliding friction coefficient of the ballast used; " + _SAND,
             False),
         Key("rolling_friction", "1", "rolling friction coefficient of the ballast used; "
             + _SAND, False),
         Key("contact_law", "1", "'hertz' (Hertz-Mindlin from the rock's E and nu); absent: "
             "linear", False),
         Key("youngs_modulus", "Pa", "Young's modulus of the stones (Hertz-Mindlin)", False),
         Key("n_stones", "1", "stones (clumps) of the specimen (Hertz-Mindlin beds)", False),
         Key("d50", "m", "mass-median sieve size of the stones (Hertz-Mindlin beds)", False),
         Key("porosity_target", "1", "porosity the bed was compacted towards "
             "(`cyclic_box.compacted_bed`)", False))),
    CRUSHING_TEST: TestAttribute(
        CRUSHING_TEST, "ballast.scenes.crushing.run",
        "a platen pressing a cylinder of bonded stones at a constant strain rate",
        (Key("platen", "1", "name of the platen wall (wall_name)"),
         Key("height", "m", "specimen height at the seat (the zero of strain)"),
         Key("area", "m^2", "cross-section of the cylinder"),
         Key("strain_rate", "1/s", "platen speed over the specimen height"),
         Key("final_strain", "1", "axial strain at which the test ends, from the seat"),
         Key("n_stones", "1", "stones (agglomerates) of the specimen"),
         Key("strength_scale", "1", "factor on the calibrated bond strengths"),
         Key("n_bonds", "1", "bonds at the start"),
         Key("seat_time", "s", "simulated time at which the platen seated"),
         Key("seat_displacement", "m", "platen descent from its start to the seat"),
         Key("seat_stress", "Pa", "axial stress that defines the seat"))),
    TRIAXIAL_TEST: TestAttribute(
        TRIAXIAL_TEST, "ballast.scenes.triaxial.Triaxial.run",
        "a cylindrical specimen under a confining pressure on its side, consolidated, then "
        "loaded by a cyclic deviator through a servo-driven top platen",
        (Key("platen_wall", "1", "name of the top platen wall (wall_name), servo-driven"),
         Key("bottom_wall", "1", "name of the bottom platen wall (fixed)"),
         Key("program", "1", "the platen force program: {type: triaxial, area [m^2], sigma3 "
             "[Pa], q_min [Pa], q_max [Pa], frequency [Hz], consolidation_time [s], ramp_time "
             "[s]}"),
         Key("confining_pressure", "Pa", "effective cell pressure sigma3' on the side"),
         Key("deviator_min", "Pa", "deviator stress q at the load minimum of a cycle"),
         Key("deviator_max", "Pa", "deviator stress q at the load maximum of a cycle"),
         Key("frequency", "Hz", "load cycles per second"),
         Key("cycles", "1", "load cycles run after t0"),
         Key("t_seat", "s", "simulated time at which the platen seated (axial stress "
             "sigma3')"),
         Key("t_consolidated", "s", "end of the isotropic consolidation: the zero of strain"),
         Key("t0", "s", "start of the first load cycle (after the ramp to q_min)"),
         Key("consolidation_time", "s", "duration of the isotropic consolidation"),
         Key("ramp_time", "s", "duration of the ramp from q = 0 to deviator_min"),
         Key("area", "m^2", "initial cross-section A0 of the specimen (the platen force is "
             "A0 (sigma3' + q))"),
         Key("diameter", "m", "initial specimen diameter (mould)"),
         Key("height", "m", "specimen height of the strike-off"),
         Key("platen_start", "m", "height of the top platen above the bottom one at the "
             "start (0.1 mm above the highest stone)"),
         Key("kn", "N/m", "normal stiffness of a sphere-platen contact (the servo's scale; "
             "Hertz-Mindlin: the tangent stiffness at the mean cycle load)"),
         Key("contact_law", "1", "contact law of the test: linear or hertz", False),
         Key("youngs_modulus", "Pa", "Young's modulus E of the stones (Hertz-Mindlin; null "
             "when the stones are given a linear normal_stiffness)", False),
         Key("poisson_ratio", "1", "Poisson's ratio of the stones", False),
         Key("friction", "1", "stone-stone sliding friction coefficient", False),
         Key("rolling_friction", "1", "stone rolling friction coefficient", False),
         Key("spheres_per_stone", "1", "spheres per stone (n_spheres / n_stones)", False),
         Key("membrane", "1", "confining cells: n_theta [1] sectors, n_z [1] rings between the "
             "platens, every [steps] between updates"),
         Key("bands", "1", "height bands of the lateral-stress measure (n_z is a multiple)"),
         Key("servo", "1", "platen servo settings: every [steps], alpha [1], v_max [m/s], "
             "layers [1], cn [N s/m]"),
         Key("porosity", "1", "porosity of the specimen as built (inner cylinder, one d50 "
             "from the mould, floor and top)"),
         Key("porosity_target", "1", "porosity aimed at when building the specimen", False),
         Key("n_spheres", "1", "spheres of the specimen (clumps: their members)"),
         Key("n_stones", "1", "stones of the specimen (spheres or clumps)"),
         Key("d50", "m", "mass-median stone size"),
         Key("dt", "s", "time step"))),
}
