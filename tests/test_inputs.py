"""Input readers: scene TOML, legacy parameter and structure files, STL/OBJ meshes.

Every bad-input test checks the exact location of the error (file, 1-based line, field) and a
part of the message that says what was expected.
"""
from pathlib import Path
import textwrap

import numpy as np
import pytest

from ballast import InputError, Scene, Sinusoid, ConstantVelocity, Fixed, Plane, Mesh
from ballast.inputs import (LEGACY_KEYS, UNUSED_KEYS, TomlLocator, read_legacy_parameters,
                            read_legacy_parameters_string, read_mesh_file, read_scene_toml,
                            read_scene_toml_string, read_structure, read_structure_string,
                            scene_from_legacy)

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "legacy"

MATERIALS = """\
[materials.granite]
density = 2700.0
youngs_modulus = 1.0e9
restitution = 0.5
friction = 0.6

[materials.steel]
density = 7800.0
youngs_modulus = 2.0e11
"""


def error_of(fn, *args, **kw):
    with pytest.raises(InputError) as info:
        fn(*args, **kw)
    return info.value


def toml_error(text, **kw):
    return error_of(read_scene_toml_string, textwrap.dedent(text), source="bed.toml", **kw)


def where(err):
    return err.file, err.line, err.field


# =============================================================== structure file: bad input
BOX = (EXAMPLES / "box.dat").read_text()


def box_with(line_no, new):
    """The example box with line ``line_no`` (1-based) replaced (None: removed)."""
    lines = BOX.splitlines()
    if new is None:
        del lines[line_no - 1]
    else:
        lines[line_no - 1] = new
    return "\n".join(lines) + "\n"


def test_structure_too_few_triangle_lines():
    err = error_of(read_structure_string, box_with(19, None), "box.dat")
    assert where(err) == ("box.dat", 1, "n_triangles")
    assert "declares 8 nodes and 10 triangles" in err.reason and "only 9" in err.reason


def test_structure_too_many_lines():
    err = error_of(read_structure_string, BOX + "1 2 3\n", "box.dat")
    assert where(err) == ("box.dat", 20, "n_triangles")
    assert "unexpected data after the 10 triangles" in err.reason


def test_structure_bad_count_line():
    err = error_of(read_structure_string, box_with(1, "8 10 3"), "box.dat")
    assert where(err) == ("box.dat", 1, "n_nodes")
    assert "expected the counts 'n_nodes n_triangles' (2 integers), got 3 values" in err.reason
    err = error_of(read_structure_string, box_with(1, "8.0 10"), "box.dat")
    assert where(err) == ("box.dat", 1, "n_nodes") and "expected an integer" in err.reason


def test_structure_unparsable_number():
    err = error_of(read_structure_string, box_with(3, "0.400 O.000 0.000"), "box.dat")
    assert where(err) == ("box.dat", 3, "y")
    assert "could not read 'O.000' as the y coordinate" in err.reason


def test_structure_wrong_column_count_and_nan():
    err = error_of(read_structure_string, box_with(4, "0.4 0.4"), "box.dat")
    assert where(err) == ("box.dat", 4, "node")
    assert "node 3: expected 3 coordinates 'x y z' [m], got 2 values" in err.reason
    err = error_of(read_structure_string, box_with(5, "0.0 nan 0.0"), "box.dat")
    assert where(err) == ("box.dat", 5, "y") and "expected a finite number" in err.reason


@pytest.mark.parametrize("bad", ["1 2 9", "0 2 3"])
def test_structure_node_index_out_of_range(bad):
    err = error_of(read_structure_string, box_with(12, bad), "box.dat")
    assert where(err) == ("box.dat", 12, "triangle")
    assert "triangle 3: node number" in err.reason and "outside 1..8" in err.reason


def test_structure_degenerate_triangle():
    # nodes 1, 2 and 1 again: zero area
    err = error_of(read_structure_string, box_with(15, "1 2 1"), "box.dat")
    assert where(err) == ("box.dat", 15, "triangle")
    assert "triangle 6 is degenerate (zero area)" in err.reason


# =============================================================== legacy parameters: bad input
PARAMS = (EXAMPLES / "parameters.txt").read_text()


def params_with(key, new):
    """The example KEY = value file with the line of ``key`` replaced (None: removed)."""
    out, found = [], 0
    for line in PARAMS.splitlines():
        if line.split("=")[0].strip() == key:
            found += 1
            if new is not None:
                out.append(new)
        else:
            out.append(line)
    assert found == 1
    return "\n".join(out) + "\n"


def line_of(text, start):
    return next(n for n, l in enumerate(text.splitlines(), 1) if l.startswith(start))


def test_legacy_unknown_key():
    text = params_with("cc", "conc = 0.3")
    err = error_of(read_legacy_parameters_string, text, "p.txt")
    assert where(err) == ("p.txt", line_of(text, "conc"), "conc")
    assert "unknown key 'conc' (expected one of: restart, pattern" in err.reason


def test_legacy_duplicate_key_case_insensitive():
    text = PARAMS + "NSTEP = 10\n"
    err = error_of(read_legacy_parameters_string, text, "p.txt")
    assert where(err) == ("p.txt", len(text.splitlines()), "nstep")
    assert f"given twice (first on line {line_of(PARAMS, 'nstep')})" in err.reason


def test_legacy_bond_model_not_p_or_c():
    text = params_with("BOND_MODEL", "BOND_MODEL = X")
    err = error_of(read_legacy_parameters_string, text, "p.txt")
    assert where(err) == ("p.txt", line_of(text, "BOND_MODEL"), "BOND_MODEL")
    assert "expected P (parallel bond) or C (contact bond), got 'X'" in err.reason


@pytest.mark.parametrize("key, bad, message", [
    ("nstep", "nstep = 2.0e5", "expected an integer, got the real number '2.0e5'"),
    ("dens", "dens = 27OO", "could not read '27OO' as a number"),
    ("eps", "eps = nan", "expected a finite number, got 'nan'"),
    ("YoungM", "YoungM = inf", "expected a finite number, got 'inf'"),
    ("restart", "restart = yes", "expected a logical (.true., .false., T, F, true, false)"),
    ("TContact", "TContact = 3", "expected one of 1, 2, got 3"),
    ("skin", "skin = 0.9", "expected a value > 1, got 0.9"),
    ("eps", "eps = 1.5", "expected a value > 0 and <= 1, got 1.5"),
])
def test_legacy_bad_values(key, bad, message):
    text = params_with(key, bad)
    err = error_of(read_legacy_parameters_string, text, "p.txt")
    assert where(err) == ("p.txt", line_of(text, bad), key)
    assert message in err.reason


def test_legacy_combined_origin_needs_three_values():
    text = params_with("XO YO ZO", "XO YO ZO = 0.0 0.0")
    err = error_of(read_legacy_parameters_string, text, "p.txt")
    assert where(err) == ("p.txt", line_of(text, "XO YO ZO"), "XO")
    assert "3 keys (XO YO ZO) need 3 values, got 2" in err.reason


def test_legacy_missing_required_key_names_file_and_key(tmp_path):
    path = tmp_path / "p.txt"
    path.write_text(params_with("amu", None))
    err = error_of(scene_from_legacy, path)
    assert (err.file, err.field) == (str(path), "amu")
    assert "required key 'amu' is missing" in err.reason


def test_legacy_namelist_errors():
    text = "&p\n nstep = 10,\n colour = 3 /\n"
    err = error_of(read_legacy_parameters_string, text, "p.nml")
    assert where(err) == ("p.nml", 3, "colour") and "unknown key 'colour'" in err.reason
    err = error_of(read_legacy_parameters_string, "&p\n nstep = 10,\n NPrint = 5\n", "p.nml")
    assert (err.file, err.line) == ("p.nml", 3)
    assert "namelist group '&p' opened on line 1 is not closed with '/'" in err.reason
    err = error_of(read_legacy_parameters_string, "&p nstep = 10,\n nstep=\n 20 /", "p.nml")
    assert where(err) == ("p.nml", 2, "nstep") and "given twice (first on line 1)" in err.reason
    err = error_of(read_legacy_parameters_string, "&p\n dens = 1.0d3 2.0 /", "p.nml")
    assert where(err) == ("p.nml", 2, "dens") and "expected 1 value, got 2" in err.reason


# ===================================================================== scene TOML: bad input
def test_toml_syntax_error_has_line():
    err = toml_error("""\
        [scene]
        gravity = [0, 0, -9.81]
        contact_law = linear
        """)
    assert where(err) == ("bed.toml", 3, "contact_law")
    assert "TOML syntax error: Invalid value" in err.reason


def test_toml_unknown_table_and_key():
    err = toml_error(MATERIALS + "\n[output]\nevery = 10\n")
    assert where(err) == ("bed.toml", 11, "output")
    assert "unknown key 'output'" in err.reason
    assert "allowed: scene, materials, spheres" in err.reason
    err = toml_error(MATERIALS + """
        [[spheres]]
        material = "granite"
        center = [0, 0, 0.1]
        radius = 0.02
        colour = "red"
        """)
    assert where(err) == ("bed.toml", 15, "colour")
    assert "unknown key 'colour' in [[spheres]] (allowed: material, center, radius" in err.reason
    err = toml_error(MATERIALS.replace("friction = 0.6", "friction = 0.6\nhardness = 3"))
    assert where(err) == ("bed.toml", 6, "hardness") and "[materials.granite]" in err.reason


@pytest.mark.parametrize("radius, message", [
    ("-0.02", "radius must be a positive length [m], got -0.02"),
    ("0.0", "radius must be a positive length [m], got 0.0"),
    ("nan", "expected radius as a length [m] (finite), got nan"),
])
def test_toml_bad_scalar_radius_in_third_block(radius, message):
    blocks = "".join(f"""
[[spheres]]
material = "granite"
center = [0, 0, {k / 10}]
radius = {radius if k == 2 else 0.02}
""" for k in range(3))
    err = toml_error(MATERIALS + blocks)
    # MATERIALS is lines 1-9; each block is a blank line, header, material, center, radius
    assert where(err) == ("bed.toml", 24, "radius")
    assert message in err.reason


def test_toml_zero_radius_in_a_multiline_list_points_at_the_element():
    err = toml_error(MATERIALS + """
        [[spheres]]
        material = "granite"
        center = [[0, 0, 0.1], [0, 0, 0.2], [0, 0, 0.3]]
        radius = [
            0.02,
            0.02,
            0.0,
        ]
        """)
    assert where(err) == ("bed.toml", 17, "radius")
    assert "radius 3 must be a positive length [m], got 0.0" in err.reason


def test_toml_radii_count_mismatch():
    err = toml_error(MATERIALS + """
        [[spheres]]
        material = "granite"
        center = [[0, 0, 0.1], [0, 0, 0.2], [0, 0, 0.3], [0, 0, 0.4], [0, 0, 0.5]]
        radius = [0.02, 0.02, 0.02, 0.02]
        """)
    assert where(err) == ("bed.toml", 14, "radius")
    assert "expected 5 radii (one per sphere) or a single value, got 4" in err.reason


def test_toml_two_component_vector():
    err = toml_error("[scene]\ngravity = [0.0, -9.81]\n")
    assert where(err) == ("bed.toml", 2, "gravity")
    assert "expected 3 numbers [x, y, z] [m/s^2], got 2" in err.reason
    err = toml_error(MATERIALS + """
        [[spheres]]
        material = "granite"
        center = [[0, 0, 0.1],
                  [0, 0.2],
                  [0, 0, 0.3]]
        radius = 0.02
        """)
    assert where(err) == ("bed.toml", 14, "center")
    assert "expected 3 numbers [x, y, z] for centre 2 [m], got 2" in err.reason


def test_toml_nan_and_inf():
    err = toml_error(MATERIALS.replace("1.0e9", "inf"))
    assert where(err) == ("bed.toml", 3, "youngs_modulus")
    assert "expected a number (finite), got inf" in err.reason
    err = toml_error(MATERIALS + """
        [[spheres]]
        material = "granite"
        center = [
            [0, 0, 0.1],
            [nan, 0, 0.2],
        ]
        radius = 0.02
        """)
    assert where(err) == ("bed.toml", 15, "center")
    assert "expected finite numbers [x, y, z] for centre 2 [m], got [nan, 0, 0.2]" in err.reason


def test_toml_unknown_material_name():
    err = toml_error(MATERIALS + """
        [[spheres]]
        material = ["granite", "basalt"]
        center = [[0, 0, 0.1], [0, 0, 0.2]]
        radius = 0.02
        """)
    assert where(err) == ("bed.toml", 12, "material")
    assert "unknown material 'basalt' (defined: granite, steel)" in err.reason
    err = toml_error(MATERIALS + """
        [[walls]]
        type = "plane"
        material = "concrete"
        point = [0, 0, 0]
        normal = [0, 0, 1]
        """)
    assert where(err) == ("bed.toml", 13, "material")
    assert "unknown material 'concrete'" in err.reason


def test_toml_missing_mesh_file(tmp_path):
    err = toml_error(MATERIALS + """
        [[walls]]
        type = "mesh"
        name = "sleeper"
        material = "steel"
        file = "sleeper.stl"
        """, base_dir=str(tmp_path))
    assert where(err) == ("bed.toml", 15, "file")
    assert "mesh file 'sleeper.stl' not found" in err.reason
    err = error_of(read_mesh_file, tmp_path / "nothere.stl")
    assert where(err) == (str(tmp_path / "nothere.stl"), None, "file")
    assert "mesh file not found" in err.reason


def test_toml_errors_of_the_scene_api_get_file_and_line():
    # a zero plane normal is rejected by Scene.add_plane, a restitution of 1.5 by Material
    err = toml_error(MATERIALS + """
        [[walls]]
        type = "plane"
        material = "steel"
        point = [0, 0, 0]
        normal = [0, 0, 0]
        """)
    assert where(err) == ("bed.toml", 15, "normal")
    assert "the plane normal must not be zero" in err.reason
    err = toml_error(MATERIALS.replace("restitution = 0.5", "restitution = 1.5"))
    assert where(err) == ("bed.toml", 4, "restitution")
    assert "expected a value <= 1, got 1.5" in err.reason
    err = toml_error(MATERIALS + """
        [[walls]]
        type = "plane"
        name = "floor"
        material = "steel"
        point = [0, 0, 0]
        normal = [0, 0, 1]

        [[walls]]
        type = "plane"
        name = "floor"
        material = "steel"
        point = [0, 0, 1]
        normal = [0, 0, -1]
        """)
    assert where(err) == ("bed.toml", 20, "name") and "'floor' is used twice" in err.reason


def test_toml_motion_errors_in_a_subtable():
    err = toml_error(MATERIALS + """
        [[walls]]
        type = "plane"
        material = "steel"
        point = [0, 0, 0]
        normal = [0, 0, 1]

        [walls.motion]
        type = "sinusoid"
        amplitude = [0, 0, 0.001]
        frequency = -5.0
        """)
    assert where(err) == ("bed.toml", 20, "motion.frequency")
    assert "expected a frequency [Hz] > 0, got -5.0" in err.reason
    err = toml_error(MATERIALS + """
        [[walls]]
        type = "plane"
        material = "steel"
        point = [0, 0, 0]
        normal = [0, 0, 1]
        motion = {type = "velocity", speed = 1.0}
        """)
    assert where(err) == ("bed.toml", 16, "motion.speed")
    assert "unknown key 'speed' for a velocity motion (allowed: type, velocity)" in err.reason


def test_toml_inline_mesh_triangle_out_of_range():
    err = toml_error(MATERIALS + """
        [[walls]]
        type = "mesh"
        material = "steel"
        vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
        triangles = [
            [0, 1, 2],
            [0, 2, 3],
        ]
        """)
    assert where(err) == ("bed.toml", 17, "triangles")
    assert "triangle 2 refers to a vertex outside 0..2" in err.reason


def test_toml_run_table_types():
    err = toml_error("[run]\nsteps = 1.5e4\n")
    assert where(err) == ("bed.toml", 2, "steps")
    assert "expected an integer, got the number 15000.0" in err.reason
    err = toml_error("[run]\nmax_overlap = 1.0\n")
    assert where(err) == ("bed.toml", 2, "max_overlap") and "< 1" in err.reason
    err = toml_error("[run]\nwrite_contacts = 1\n")
    assert where(err) == ("bed.toml", 2, "write_contacts")
    assert "expected true or false" in err.reason


def test_toml_sphere_file_errors(tmp_path):
    (tmp_path / "bed.xyz").write_text("# x y z r\n0 0 0.1 0.02\n0 0 0.2 -0.02\n")
    err = toml_error(MATERIALS + '\n[[spheres]]\nmaterial = "granite"\nfile = "bed.xyz"\n',
                     base_dir=str(tmp_path))
    assert where(err) == (str(tmp_path / "bed.xyz"), 3, "r")
    assert "the radius must be a positive length [m], got -0.02" in err.reason
    (tmp_path / "bed3.xyz").write_text("0 0 0.1\n0 0 0.2\n")
    err = toml_error(MATERIALS + '\n[[spheres]]\nmaterial = "granite"\nfile = "bed3.xyz"\n',
                     base_dir=str(tmp_path))
    assert where(err) == ("bed.toml", 13, "radius")
    assert "has 3 columns (x y z): give radius [m]" in err.reason


def test_toml_legacy_table_is_checked():
    err = toml_error('[legacy]\nnstep = 100\n"DMAX/D" = 1.2\ncolour = 1\n')
    assert where(err) == ("bed.toml", 4, "colour") and "unknown legacy key" in err.reason
    err = toml_error('[legacy]\nBOND_MODEL = "Q"\n')
    assert where(err) == ("bed.toml", 2, "BOND_MODEL") and "\"P\" (parallel bond)" in err.reason


# ====================================================================== mesh files: bad input
def test_obj_with_quads_and_empty_stl(tmp_path):
    obj = tmp_path / "quad.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    err = error_of(read_mesh_file, obj)
    assert where(err) == (str(obj), 5, "triangles")
    assert "the mesh has 1 quad cell; only triangles are supported" in err.reason
    stl = tmp_path / "empty.stl"
    stl.write_text("solid empty\nendsolid empty\n")
    err = error_of(read_mesh_file, stl)
    assert where(err) == (str(stl), None, "triangles") and "the mesh is empty" in err.reason


def test_ascii_stl_degenerate_facet_has_line(tmp_path):
    stl = tmp_path / "flat.stl"
    facet = ("facet normal 0 0 1\n outer loop\n  vertex {}\n  vertex {}\n  vertex {}\n"
             " endloop\nendfacet\n")
    stl.write_text("solid s\n" + facet.format("0 0 0", "1 0 0", "0 1 0")
                   + facet.format("0 0 0", "1 0 0", "2 0 0") + "endsolid s\n")
    err = error_of(read_mesh_file, stl)
    assert where(err) == (str(stl), 9, "triangles")
    assert "triangle 2 is degenerate" in err.reason


# ======================================================================= legacy: good input
def test_legacy_examples_both_forms_give_identical_dicts():
    a = read_legacy_parameters(EXAMPLES / "parameters.txt")
    b = read_legacy_parameters(EXAMPLES / "parameters.nml")
    assert a.layout == "lines" and b.layout == "namelist"
    assert dict(a) == dict(b)
    assert list(a) == list(LEGACY_KEYS)           # every key, canonical spelling, in order
    assert a["restart"] is False and a["BOND_MODEL"] == "P" and a["YoungM"] == 1e9
    assert (a["XO"], a["YO"], a["ZO"]) == (0.0, 0.0, 0.0)
    assert a.lines["XO"] == a.lines["ZO"] == line_of(PARAMS, "XO YO ZO")
    assert b.lines["gz"] == 13 and b.lines["TContact"] == 15


def test_legacy_syntax_variants():
    p = read_legacy_parameters_string(
        "# comment\nRESTART = .TRUE. ! trailing\ndmax_d = 1.5\nDMIN/D=5.0D-1\n"
        "bond_model = 'c'\nIsEaRh = 7\n")
    assert dict(p) == {"restart": True, "DMAX/D": 1.5, "DMIN/D": 0.5, "BOND_MODEL": "C",
                       "isearch": 7}
    for word, value in ((".true.", True), ("T", True), ("true", True), (".F.", False),
                        ("f", False), ("FALSE", False)):
        assert read_legacy_parameters_string(f"restart = {word}")["restart"] is value
    q = read_legacy_parameters_string("$params restart=T nstep=5\n  D=4d-2, XO YO ZO = 1 2 3 $end")
    assert dict(q) == {"restart": True, "nstep": 5, "D": 0.04, "XO": 1.0, "YO": 2.0, "ZO": 3.0}


def test_legacy_mapping_lands_where_stated():
    scene = scene_from_legacy(EXAMPLES / "parameters.txt", EXAMPLES / "box.dat")
    ballast, wall = scene.materials
    assert ballast.name == "ballast" and wall.name == "wall"
    assert (ballast.density, ballast.youngs_modulus) == (2700.0, 1e9)
    assert (ballast.stiffness_ratio, ballast.damping_ratio) == (0.5, 0.5)
    assert (ballast.friction, ballast.restitution, ballast.rolling_friction) == (0.6, 0.5, 0.05)
    assert (wall.density, wall.youngs_modulus, wall.stiffness_ratio, wall.damping_ratio) == \
        (2700.0, 1e9, 0.5, 0.5)
    assert (wall.friction, wall.restitution, wall.rolling_friction) == (0.5, 0.5, 0.05)
    assert scene.gravity == (0.0, 0.0, -9.81)
    assert scene.contact_law == "linear"
    assert scene.skin == pytest.approx(0.2 * 0.04)
    assert scene.run_settings == {"steps": 200000, "frames": 100, "icont": 2, "isearch": 20,
                                  "wall_slots": 10}
    assert scene.legacy == dict(read_legacy_parameters(EXAMPLES / "parameters.txt"))
    # a bed of spheres (no BLOCKS key) has no bonds: the bond keys change nothing in its run
    # (they stay the defaults of agglomerates added in Python, docs/bonds.md); generation
    # keys: ballast.scenes.legacy_specimen
    assert scene.unused_keys == [k for k in LEGACY_KEYS
                                 if k in UNUSED_KEYS + ("BOND_MODEL", "RPBN", "BSTRENGTH")]
    assert set(scene.unused_keys) == {"mxnb", "BOND_MODEL", "RPBN", "BSTRENGTH"}
    (mesh,) = scene.walls
    assert isinstance(mesh, Mesh) and mesh.name == "structure" and mesh.material == 1
    assert mesh.triangles.shape == (10, 3) and scene.n_spheres == 0


def test_legacy_hertz_law():
    text = params_with("TContact", "TContact = 2")
    assert scene_from_legacy(read_legacy_parameters_string(text)).contact_law == "hertz"


# ========================================================================== files: good input
def test_structure_example_reads_to_an_open_box_with_inward_normals():
    v, t = read_structure(EXAMPLES / "box.dat")
    assert v.dtype == np.float64 and v.shape == (8, 3)
    assert t.dtype == np.int64 and t.shape == (10, 3) and t.min() == 0 and t.max() == 7
    np.testing.assert_allclose(v.max(axis=0) - v.min(axis=0), [0.4, 0.4, 0.3])
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    normal = np.cross(b - a, c - a)
    inward = np.einsum("ij,ij->i", normal, np.array([0.2, 0.2, 0.15]) - (a + b + c) / 3)
    assert np.all(inward > 0)
    # open top: no triangle lies in z = 0.3
    assert not np.any(np.all(np.isclose(v[t][:, :, 2], 0.3), axis=1))


def _cube():
    v = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0),
                  (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)], float) * 0.5
    t = np.array([(0, 2, 1), (0, 3, 2), (4, 5, 6), (4, 6, 7), (0, 1, 5), (0, 5, 4),
                  (1, 2, 6), (1, 6, 5), (2, 3, 7), (2, 7, 6), (3, 0, 4), (3, 4, 7)])
    return v, t


def _edges_shared_twice(t):
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return np.all(counts == 2)


@pytest.mark.parametrize("binary", [True, False])
def test_stl_written_with_meshio_reads_back_with_merged_vertices(tmp_path, binary):
    import meshio
    v, t = _cube()
    path = tmp_path / "cube.stl"
    meshio.write(path, meshio.Mesh(v, [("triangle", t)]), file_format="stl", binary=binary)
    if binary:
        assert path.stat().st_size == 84 + 50 * 12
    rv, rt = read_mesh_file(path)
    assert rv.shape == (8, 3) and rt.shape == (12, 3)
    assert _edges_shared_twice(rt)
    np.testing.assert_allclose(rv[rt], v[t])      # same triangles, same corner order


def test_stl_merges_corners_within_tolerance(tmp_path):
    import meshio
    v, t = _cube()
    corners = v[t].reshape(-1, 3)
    corners = corners + 1e-9 * np.arange(len(corners))[:, None] % 3   # tiny jitter
    path = tmp_path / "jitter.stl"
    meshio.write(path, meshio.Mesh(corners, [("triangle", np.arange(36).reshape(12, 3))]),
                 file_format="stl", binary=False)
    rv, rt = read_mesh_file(path)
    assert rv.shape == (8, 3) and _edges_shared_twice(rt)


def test_obj_reads(tmp_path):
    path = tmp_path / "tri.obj"
    path.write_text("# two triangles\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                    "f 1 2 3\nf 1/1 3/3 4/4\n")
    v, t = read_mesh_file(path)
    assert v.shape == (4, 3) and t.tolist() == [[0, 1, 2], [0, 2, 3]]


# ======================================================================= scene TOML: good input
def python_scene(interleaved=False):
    scene = Scene(gravity=(0.0, 0.0, -9.81), contact_law="hertz", skin=0.002)
    scene.add_material("granite", density=2700.0, youngs_modulus=1e9, restitution=0.5,
                       friction=0.6, rolling_friction=0.05)
    scene.add_material("steel", density=7800.0, normal_stiffness=1e7, poisson_ratio=0.3)
    rng = np.random.default_rng(3)
    c = rng.uniform(0, 0.4, (7, 3))
    r = rng.uniform(0.01, 0.03, 7)
    scene.add_spheres(c[:4], r[:4], "granite", velocities=rng.normal(size=(4, 3)))
    scene.add_spheres(c[4:], r[4:], "steel", angular_velocities=rng.normal(size=(3, 3)),
                      fixed=[True, False, True])
    if interleaved:
        scene.add_sphere(center=(0.1, 0.2, 0.3), radius=0.015, material="granite")
    scene.add_plane(point=(0, 0, 0), normal=(0, 0, 1), material="steel", name="floor",
                    motion=Sinusoid((0.0, 0.0, 0.001), 5.0, 0.25))
    v, t = _cube()
    scene.add_mesh(v, t, material="steel", name="sleeper",
                   motion=ConstantVelocity((0.0, 0.0, -0.01)))
    scene.run_settings = {"steps": 1000, "dt": 1e-6, "output": "run.h5", "write_contacts": True}
    return scene


def assert_same_scene(a, b):
    assert (a.gravity, a.contact_law, a.skin) == (b.gravity, b.contact_law, b.skin)
    assert a.materials == b.materials
    for key in a.spheres:
        assert np.array_equal(a.spheres[key], b.spheres[key]), key
        assert a.spheres[key].dtype == b.spheres[key].dtype, key
    assert len(a.walls) == len(b.walls)
    for wa, wb in zip(a.walls, b.walls):
        assert type(wa) is type(wb) and (wa.name, wa.material) == (wb.name, wb.material)
        assert wa.motion == wb.motion
        if isinstance(wa, Plane):
            assert np.array_equal(wa.point, wb.point) and np.array_equal(wa.normal, wb.normal)
        else:
            assert np.array_equal(wa.vertices, wb.vertices)
            assert np.array_equal(wa.triangles, wb.triangles)
    assert a.run_settings == b.run_settings and a.legacy == b.legacy


@pytest.mark.parametrize("interleaved", [False, True])
def test_python_scene_round_trips_through_toml(interleaved):
    scene = python_scene(interleaved)
    text = scene.to_toml()
    back = read_scene_toml_string(text)
    assert_same_scene(scene, back)
    assert isinstance(back.walls[0].motion, Sinusoid) and back.walls[0].motion.phase == 0.25
    assert back.to_toml() == text


def test_legacy_scene_round_trips_through_toml():
    scene = scene_from_legacy(EXAMPLES / "parameters.nml", EXAMPLES / "box.dat")
    back = read_scene_toml_string(scene.to_toml())
    assert_same_scene(scene, back)
    assert back.unused_keys == scene.unused_keys


def test_scene_file_with_referenced_files(tmp_path):
    (tmp_path / "bed.xyz").write_text("# x y z\n0.1 0.1 0.1\n0.2 0.1 0.1  # second\n"
                                      "0.1 0.2 1.0d-1\n")
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "box.dat").write_text(BOX)
    (tmp_path / "bed.toml").write_text(MATERIALS + """
[scene]
gravity = [0, 0, -9.81]
contact_law = "linear"

[[spheres]]
material = "granite"
file = "bed.xyz"
radius = [0.02, 0.025, 0.03]
velocity = [0, 0, -1]
fixed = false

[[walls]]
type = "mesh"
name = "box"
material = "steel"
structure = "meshes/box.dat"
scale = 2.0
offset = [1, 0, 0]
motion = {type = "fixed"}
""")
    scene = read_scene_toml(tmp_path / "bed.toml")
    assert scene.n_spheres == 3
    np.testing.assert_array_equal(scene.spheres["radius"], [0.02, 0.025, 0.03])
    np.testing.assert_array_equal(scene.spheres["velocity"], [[0, 0, -1]] * 3)
    np.testing.assert_array_equal(scene.spheres["center"][2], [0.1, 0.2, 0.1])
    box = scene.walls[0]
    assert box.name == "box" and isinstance(box.motion, Fixed)
    np.testing.assert_allclose(box.vertices.min(axis=0), [1, 0, 0])
    np.testing.assert_allclose(box.vertices.max(axis=0), [1.8, 0.8, 0.6])


def test_minimal_scene_and_defaults():
    scene = read_scene_toml_string(MATERIALS + """
[[spheres]]
material = "granite"
center = [0, 0, 0.1]
radius = 0.02
""")
    assert scene.gravity == (0.0, 0.0, -9.81) and scene.contact_law == "linear"
    assert scene.skin is None and scene.n_spheres == 1 and scene.walls == []
    assert scene.run_settings == {} and scene.legacy == {} and scene.unused_keys == []


def test_locator_paths():
    text = textwrap.dedent("""\
        # comment with [brackets] and key = value
        [scene]
        gravity = [0, 0, -9.81]   # trailing

        [[spheres]]
        "material" = 'granite'
        note = \"\"\"two
        lines\"\"\"
        center = [
          [0, 0, 0],  # [1, 2]
          [1, 1, 1],
        ]

        [[walls]]
        motion = {type = "sinusoid", amplitude = [0, 0, 1], frequency = 2}

        [[walls]]
        [walls.motion]
        type = "fixed"
        """)
    loc = TomlLocator(text)
    assert loc.locate(("scene", "gravity")) == 3
    assert loc.locate(("spheres", 0, "material")) == 6
    assert loc.locate(("spheres", 0, "center")) == 9
    assert loc.locate(("spheres", 0, "center", 1)) == 11
    assert loc.locate(("spheres", 0, "radius")) == 5          # missing key: its block header
    assert loc.locate(("walls", 0, "motion", "frequency")) == 15
    assert loc.locate(("walls", 1, "motion", "type")) == 19
    assert loc.locate(("walls", 1)) == 17


def test_the_documented_example_parses():
    doc = (Path(__file__).resolve().parent.parent / "docs" / "scene-format.md").read_text()
    example = doc.split("```toml\n", 1)[1].split("```", 1)[0]
    scene = read_scene_toml_string(example, source="scene-format.md")
    assert scene.n_spheres == 4 and [m.name for m in scene.materials] == ["granite", "steel"]
    assert [w.name for w in scene.walls] == ["floor", "sleeper"]
    assert scene.spheres["fixed"].tolist() == [False, False, True, False]
    assert scene.run_settings["steps"] == 100000 and scene.legacy["DMAX/D"] == 1.25
    assert scene.unused_keys == ["NFILL", "DMAX/D"]   # BOND_MODEL sets bond defaults


def test_legacy_manual_glosses_and_extension_keys():
    # the manual's "Reflection Coefficient" glosses the restitution coefficient (eps); its
    # "XO，YO，ZO" uses full-width commas; BLOCKS takes the kinds of Figure 5.4 ("inlaid": clump)
    p = read_legacy_parameters_string("Reflection Coefficient = 0.4\nXO，YO，ZO = 1 2 3\n"
                                      "BLOCKS = inlaid\nNSPB = 4\nBLOCKFILE = 'my bed.blocks'\n")
    assert dict(p) == {"eps": 0.4, "XO": 1.0, "YO": 2.0, "ZO": 3.0, "BLOCKS": "clump",
                       "NSPB": 4, "BLOCKFILE": "my bed.blocks"}
    err = error_of(read_legacy_parameters_string, "eps = 0.5\nreflection coefficient = 0.4\n",
                   "p.txt")
    assert where(err) == ("p.txt", 2, "eps") and "twice" in err.reason
    err = error_of(read_legacy_parameters_string, "BLOCKS = cubes\n", "p.txt")
    assert where(err) == ("p.txt", 1, "BLOCKS") and "sphere, clump, bonded" in err.reason
    q = read_legacy_parameters_string("&p Reflection_Coefficient = 0.3, BLOCKS = 'bonded' /")
    assert dict(q) == {"eps": 0.3, "BLOCKS": "bonded"}
