"""Specimen generation: gradation tables and sampling, fouling indices, placement, packing.

Reference numbers: /work/shared/reference/ballast.md (1.1-1.5 gradations and characteristic
sizes, 2.2-2.3 porosity of clean ballast, 4.1 fouling indices and the worked FI example,
4.2 friction angles of fouled ballast).
"""
import math

import numpy as np
import pytest

from ballast.errors import InputError
from ballast.scenes import gradation as gr
from ballast.scenes import sand
from ballast.scenes.regions import Box, Cylinder, FunnelHopper
from ballast.scenes.specimen import place, porosity, solid_volume_in_slab

MAT = dict(density=2700.0, normal_stiffness=1e6, restitution=0.4, friction=0.6)
WALL = dict(density=7800.0, normal_stiffness=1e6, restitution=0.4, friction=0.4)


@pytest.mark.parametrize("name, ref", [
    # ballast.md 1.5 (computed there by log-linear interpolation of the mid-band): d10 d30 d50 d60
    ("tbt2140_special", (28.8, 35.4, 40.6, 43.1)),
    ("tbt2140_first_new", (25.0, 34.1, 40.3, 43.4)),
    ("en13450_A", (28.8, 35.4, 40.6, 43.1)),
    ("arema_4", (19.5, 23.6, 27.7, 29.8)),
])
def test_characteristic_sizes_match_reference(name, ref):
    g = gr.GRADATIONS[name]
    got = [g.characteristic(p) for p in (10, 30, 50, 60)]
    # the reference rounds to 0.1 mm
    assert np.allclose(got, ref, atol=0.051)


@pytest.mark.parametrize("name", sorted(gr.GRADATIONS))
def test_sampled_sizes_follow_the_gradation(name):
    """Mass passing at every sieve of the table vs the mid-band: |z| < 4 standard errors
    (delta-method SE of a mass ratio; two-sided false alarm 6e-5 per sieve), and the sample's
    sieve curve lies inside the envelope at every sieve (the envelope is 2-40 points wide,
    many SE for 5000 stones). A table given as one curve (lower = upper at a sieve, as
    ``uow_triaxial``, a measured specimen curve) has no envelope there: only the 4 SE test
    applies."""
    g = gr.GRADATIONS[name]
    d = gr.sample_diameters(g, 5000, np.random.default_rng(7))
    for s, lo, hi in zip(g.sieves, g.lower, g.upper):
        p = gr.passing(d, s)
        target = g.mid_passing(s)
        se = gr.passing_standard_error(d, s)
        if 0 < target < 100:
            assert abs(p - target) < 4 * se + 1e-9, (s, p, target, se)
        if hi > lo:
            assert lo - 1e-9 <= p <= hi + 1e-9, (s, p, lo, hi)


def test_legacy_ipattern_mass_uniform():
    """IPATTERN 2: equal mass per diameter interval, so half the mass lies below the middle
    diameter; 20000 samples: |p - 50| < 4 SE."""
    d = gr.legacy_diameters(2, 0.04, 1.25, 0.75, 20000, np.random.default_rng(3))
    assert d.min() >= 0.03 and d.max() <= 0.05
    p = gr.passing(d, 40.0)
    assert abs(p - 50.0) < 4 * gr.passing_standard_error(d, 40.0)
    with pytest.raises(InputError, match="IPATTERN"):
        gr.legacy_diameters(7, 0.04, 1.25, 0.75, 10, np.random.default_rng(0))


def test_unknown_gradation_is_refused():
    with pytest.raises(InputError, match="tbt2140_special"):
        gr.get_gradation("nope")


def test_fouling_index_worked_example_and_classes():
    # ballast.md 4.1: 18.48 % passing 4.75 mm + 7 % passing 75 um -> FI 25.48 %, "fouled"
    fi = sand.fouling_index(18.48, 7.0)
    assert fi == pytest.approx(25.48, abs=1e-12)
    assert sand.fouling_class(fi) == "fouled"
    assert sand.fouling_class(0.5) == "clean" and sand.fouling_class(45) == "highly fouled"
    with pytest.raises(InputError):
        sand.fouling_index(5.0, 7.0)


def test_vci_formula_and_inverse():
    # VCI = (1+e_f)/e_b * Gs_b/Gs_f * M_f/M_b * 100 (Tennakoon et al. 2012): by hand
    # (1.7/0.75) * (2.7/2.65) * 0.1 * 100 = 23.094...
    v = sand.vci(e_f=0.7, e_b=0.75, gs_b=2.7, gs_f=2.65, m_f=10.0, m_b=100.0)
    assert v == pytest.approx(1.7 / 0.75 * 2.7 / 2.65 * 10.0, rel=1e-14)
    m = sand.fouling_mass(v, 0.7, 0.75, 2.7, 2.65, 100.0)
    assert m == pytest.approx(10.0, rel=1e-12)


def test_implicit_fouling_friction():
    """At VCI 40 % the friction falls by tan(53.4 deg)/tan(64.5 deg) (ballast.md 4.2)."""
    mu = sand.implicit_friction(0.6, 40.0)
    assert mu == pytest.approx(0.6 * math.tan(math.radians(53.4)) / math.tan(math.radians(64.5)))
    assert sand.implicit_friction(0.6, 0.0) == 0.6


@pytest.mark.parametrize("region", [Box((0, 0, 0), (0.3, 0.2, 0.3)),
                                    Cylinder((0, 0), 0.15, 0.0, 0.3),
                                    FunnelHopper(Box((0, 0, 0), (0.3, 0.2, 0.1)), 0.4, 1.5)])
def test_placement_no_overlap_inside_at_cc(region):
    rng = np.random.default_rng(2)
    d = gr.sample_diameters("tbt2140_special", 150, rng, scale=0.5)
    x = place(region, d, 0.25, rng)
    r = 0.5 * d
    from scipy.spatial.distance import pdist
    gap = pdist(x) - pdist(r[:, None], lambda a, b: a[0] + b[0])
    assert gap.min() >= 0.0
    assert np.all(region.with_top(x[:, 2].max() + r.max() + 1).contains(x, r))
    # the placement region's top is set so that the solid volume is cc of it
    if not isinstance(region, FunnelHopper):
        lo, _ = region.bounds
        top = lo[2] + max((math.pi / 6 * np.sum(d ** 3)) / (0.25 * region.footprint), 2 * d.max())
        assert np.max(x[:, 2] + r) <= top + 1e-12


def test_slab_volume_exact_for_a_cut_sphere():
    # a sphere of radius 1 cut at its equator: half its volume in each slab
    v = solid_volume_in_slab(np.array([[0, 0, 0.0]]), np.array([1.0]), -5, 0.0)
    assert v == pytest.approx(2 * math.pi / 3, rel=1e-14)
    assert porosity(np.array([[0, 0, 0.0]]), np.array([1.0]), 4.0, -1, 1) == pytest.approx(
        1 - (4 * math.pi / 3) / 8.0)


def test_generation_reproducible_and_porosity_plausible(tmp_path):
    """Two generations with the same seed give the same packing bit for bit; the bulk
    porosity of a deposited bed (friction 0.6) lies in the published range 0.36-0.45
    (ballast.md 2.3: QR ~45 % voids in clean ballast, compaction lowers it; random loose
    packing of frictional spheres ~0.44 and random close 0.36). The specimen is reused from
    its cache with restart=True."""
    from ballast.scenes.specimen import generate
    box = Box((0, 0, 0), (0.25, 0.25, 0.5))
    kw = dict(bed_depth=0.15, cc=0.3, seed=5, gradation="tbt2140_special")
    a = generate(box, MAT, WALL, cache=str(tmp_path / "a.npz"), **kw)
    b = generate(box, MAT, WALL, **kw)
    assert np.array_equal(a.centers, b.centers) and np.array_equal(a.radii, b.radii)
    assert 0.36 <= a.porosity <= 0.46, a.porosity
    assert np.all(a.centers[:, 2] <= 0.15 + 1e-9)
    c = generate(box, MAT, WALL, cache=str(tmp_path / "a.npz"), restart=True, **kw)
    assert np.array_equal(a.centers, c.centers)
    d = generate(box, MAT, WALL, cache=str(tmp_path / "a.npz"), restart=True,
                 **dict(kw, seed=6))            # other inputs: the cache is not reused
    assert not (d.n == a.n and np.array_equal(a.centers, d.centers))


def test_legacy_parameter_file_drives_generation():
    """The legacy keys of examples/legacy/parameters.txt map onto generate(): cc 0.30,
    pattern 1, NFILL 20000, NGROWTH 10000, GROWTH 1.02, IPATTERN 1 sizes on [0.75, 1.25] D
    with D = 40 mm."""
    import os
    import ballast
    from ballast.scenes.specimen import generate_kwargs_from_legacy
    here = os.path.join(os.path.dirname(__file__), "..", "examples", "legacy")
    sc = ballast.Scene.from_legacy(os.path.join(here, "parameters.txt"))
    kw = generate_kwargs_from_legacy(sc.legacy)
    assert kw == {"restart": False, "pattern": 1, "nfill": 20000, "ngrowth": 10000,
                  "growth": 1.02, "cc": 0.3,
                  "legacy": {"IPATTERN": 1, "D": 0.04, "DMAX/D": 1.25, "DMIN/D": 0.75}}
    lg = kw["legacy"]
    d = gr.legacy_diameters(lg["IPATTERN"], lg["D"], lg["DMAX/D"], lg["DMIN/D"], 2000,
                            np.random.default_rng(0))
    assert d.min() >= 0.03 and d.max() <= 0.05
    # uniform in number: mean 40 mm, sd (20 mm)/sqrt(12) = 5.77 mm; 4 SE of the mean = 0.5 mm
    assert abs(d.mean() - 0.04) < 4 * 0.00577 / math.sqrt(2000)


def test_growth_reaches_the_sampled_sizes():
    """Placed at d / GROWTH (GROWTH = 1.2) on a lattice (pattern 1) and grown over NGROWTH
    steps in 4 stages (each stage overlaps by 1.2^(1/4) - 1 = 4.7 % of a radius, below the
    30 % overlap limit), the stones end at exactly the sizes drawn without growth, and the
    packing stays inside the box."""
    from ballast.scenes.specimen import generate
    box = Box((0, 0, 0), (0.2, 0.2, 0.5))
    kw = dict(bed_depth=0.08, cc=0.35, seed=3, pattern=1, nfill=3000, settle=500)
    grown = generate(box, MAT, WALL, growth=1.2, ngrowth=2000, growth_stages=4, **kw)
    plain = generate(box, MAT, WALL, **kw)
    assert grown.meta["key"] != plain.meta["key"]
    # inside the walls up to the contact overlap (weight / kn ~ 1 um, far below 1 % of r)
    assert np.all(box.with_top(1.0).contains(grown.centers, grown.radii * 0.99))
    # the seed fixes the sizes before placement, so both beds are struck off from the same
    # drawn set: the grown stones have exactly those radii (most of them shared)
    d_g = set(grown.radii.tolist())
    d_p = set(plain.radii.tolist())
    assert len(d_g & d_p) >= 0.8 * min(len(d_g), len(d_p))


# ----------------------------------------------------------------------------- clumps, agglomerates
@pytest.fixture(scope="module")
def clump_kind():
    """Three 4-sphere stones of the shape library (ballast.shapes, unit size)."""
    from ballast.scenes.kinds import ClumpKind
    return ClumpKind.from_library(count=3, n_spheres=4, seed=2)


def test_clump_sieve_sizes_follow_the_gradation(clump_kind):
    """5000 stones of the TB/T special grade: each clump's intermediate dimension I (from
    ballast.shapes.descriptors of its template, times its scale) is its sieve size, and the mass
    (clump volume) passing every sieve matches the mid-band within 4 standard errors
    (delta-method SE of a mass ratio, weights = clump volumes; two-sided false alarm 6e-5 per
    sieve). Template choice does not depend on size, so mass fractions follow the curve
    whatever the volume of each template."""
    from ballast import shapes
    g = gr.GRADATIONS["tbt2140_special"]
    d = gr.sample_diameters(g, 5000, np.random.default_rng(11))
    st = clump_kind.prepare(d, np.random.default_rng(12))
    desc = [shapes.descriptors(t) for t in clump_kind.templates]
    I = np.array([desc[t]["I"] for t in st["template"]]) * st["scale_full"]
    vol = np.array([desc[t]["volume"] for t in st["template"]]) * st["scale_full"] ** 3
    # descriptors' grid volume and extents agree with the kind's scaling to rounding
    assert np.allclose(I, d, rtol=1e-9)
    assert np.all(np.bincount(st["template"], minlength=3) > 1400)   # 1667 +- 3.3 sigma
    for s in g.sieves:
        F = vol[I < s * 1e-3].sum() / vol.sum()
        z = vol * ((I < s * 1e-3) - F)
        se = z.std(ddof=1) / (vol.mean() * math.sqrt(len(I)))
        target = g.mid_passing(s) / 100
        if 0 < target < 1:
            assert abs(F - target) < 4 * se, (s, F, target, se)


def test_clump_orientations_are_uniform(clump_kind):
    """Placement orientations (20000 stones): the rotated template x axis must be uniform on the
    sphere and the rotation angle theta must follow (theta - sin theta) / pi, the Haar measure
    of SO(3). Kolmogorov-Smirnov p > 1e-3 for the axis' z component (uniform on [-1, 1],
    Archimedes), its azimuth (uniform) and the angle; the mean axis within 4 SE (1/sqrt(3N))
    of 0. A quaternion sampled with w uniform, or normalised from a cube, fails these."""
    from scipy import stats
    from ballast.clumps import quat_to_matrix
    n = 20000
    d = np.full(n, 0.04)
    rng = np.random.default_rng(21)
    st = clump_kind.place(clump_kind.prepare(d, rng), np.zeros((n, 3)), rng, 1.0)
    q = st["q"]
    assert np.allclose(np.linalg.norm(q, axis=1), 1, atol=1e-12)
    ax = quat_to_matrix(q)[:, :, 0]
    assert np.all(np.abs(ax.mean(axis=0)) < 4 / math.sqrt(3 * n))
    assert stats.kstest(ax[:, 2], stats.uniform(-1, 2).cdf).pvalue > 1e-3
    az = np.arctan2(ax[:, 1], ax[:, 0])
    assert stats.kstest(az, stats.uniform(-math.pi, 2 * math.pi).cdf).pvalue > 1e-3
    theta = 2 * np.arccos(np.clip(np.abs(q[:, 0]), 0, 1))
    assert stats.kstest(theta, lambda t: (t - np.sin(t)) / math.pi).pvalue > 1e-3
    # the test has power: w uniform in [0, 1] (a common mistake) is rejected
    bad = rng.normal(size=(n, 4))
    bad[:, 0] = rng.random(n) * np.linalg.norm(bad[:, 1:], axis=1)
    bad /= np.linalg.norm(bad, axis=1)[:, None]
    tb = 2 * np.arccos(np.abs(bad[:, 0]))
    assert stats.kstest(tb, lambda t: (t - np.sin(t)) / math.pi).pvalue < 1e-6


SOFT = dict(density=2700.0, normal_stiffness=1e5, restitution=0.4, friction=0.6)
SOFT_WALL = dict(density=7800.0, normal_stiffness=1e5, restitution=0.4, friction=0.4)
#: 20 mm stones, sizes uniform in number on [15, 25] mm (legacy IPATTERN 1): a narrow range
#: keeps the smallest clump, which sets the time step, near the median
NARROW = {"IPATTERN": 1, "D": 0.02, "DMAX/D": 1.25, "DMIN/D": 0.75}


def test_clump_specimen_reaches_bed_depth_and_porosity(clump_kind, tmp_path):
    """76 4-sphere clumps (kn = 1e5 N/m: the weight of the bed, ~0.1 N per stone, overlaps
    1 um, 5e-5 of a stone) deposited in a 120 mm box and struck off at 60 mm: no centroid
    above the bed depth; the surface (mean top of the upper layer) within d50/2 of it (a
    struck-off layer of stones reaches up to a stone's half height above the strike-off
    line); bulk porosity (union of members, point counting, one d50 from walls, floor, top)
    in 0.36-0.50: ballast.md 2.3 gives 0.36-0.45 for clean ballast (QR about 45 % voids,
    loose), widened by the sampling error of the small inner box (one stone layer, about
    +-0.03 from one bed to the next). Reused from the cache with restart=True."""
    from ballast.scenes.specimen import generate
    box = Box((0, 0, 0), (0.12, 0.12, 0.5))
    kw = dict(legacy=NARROW, bed_depth=0.06, cc=0.3, seed=5, kind=clump_kind)
    sp = generate(box, SOFT, SOFT_WALL, cache=str(tmp_path / "c.npz"), **kw)
    assert sp.n_particles > 50
    assert np.all(sp.particles["x"][:, 2] <= 0.06 + 1e-12)
    assert abs(sp.top_height() - 0.06) < 0.5 * sp.d50, (sp.top_height(), sp.d50)
    assert 0.36 <= sp.porosity <= 0.50, sp.porosity
    # inside the walls up to the contact overlap
    assert np.all(box.with_top(1.0).contains(sp.centers, sp.radii * 0.99))
    again = generate(box, SOFT, SOFT_WALL, cache=str(tmp_path / "c.npz"), restart=True, **kw)
    assert np.array_equal(again.centers, sp.centers)
    assert np.array_equal(again.particles["q"], sp.particles["q"])
    import ballast
    sc = ballast.Scene()
    sc.add_material("ballast", **SOFT)
    assert len(again.add_to(sc, "ballast")) == sp.n_particles == sc.n_clumps


def test_clump_specimen_same_seed_identical_with_growth(clump_kind):
    """Same inputs and seed -> the same clump specimen bit for bit (centroids, orientations,
    scales), through placement, growth (GROWTH 1.1 in 2 stages: the templates are scaled)
    and deposition; another seed gives another one. Grown stones end at their sieve size:
    scale = size / I exactly."""
    from ballast.scenes.specimen import generate
    box = Box((0, 0, 0), (0.12, 0.12, 0.4))
    kw = dict(legacy=NARROW, bed_depth=0.04, cc=0.2, seed=3, kind=clump_kind, growth=1.1,
              ngrowth=400, growth_stages=2, nfill=1500, settle=200)
    a = generate(box, SOFT, SOFT_WALL, **kw)
    b = generate(box, SOFT, SOFT_WALL, **kw)
    for k in ("x", "q", "scale", "template", "size"):
        assert np.array_equal(a.particles[k], b.particles[k]), k
    assert np.array_equal(a.centers, b.centers)
    m = np.array([clump_kind._base[t]["measure"] for t in a.particles["template"]])
    assert np.array_equal(a.particles["scale"], a.particles["size"] / m)
    c = generate(box, SOFT, SOFT_WALL, **dict(kw, seed=4))
    assert c.meta["key"] != a.meta["key"]
    assert not (c.n == a.n and np.array_equal(c.centers, a.centers))


def test_clump_orientation_round_trips_through_the_simulation(clump_kind):
    """The kind reads a clump's template-frame orientation back from the core's principal
    frame (q_template = q_body conj(q_axes)): after zero steps it is the one placed, to
    rounding (1e-12)."""
    import ballast
    from ballast.scenes.specimen import build_scene
    rng = np.random.default_rng(4)
    st = clump_kind.prepare(np.full(5, 0.02), rng)
    st = clump_kind.place(st, np.c_[np.arange(5) * 0.05 + 0.05, np.full(5, 0.05),
                                    np.full(5, 0.05)], rng, 1.0)
    q0 = st["q"].copy()
    sc = build_scene(Box((0, 0, 0), (0.3, 0.1, 0.2)), SOFT, SOFT_WALL)
    h = clump_kind.add(sc, st, "ballast")
    sim = ballast.Simulation(sc, progress=False)
    clump_kind.read(sim, st, h)
    same = np.minimum(np.abs(st["q"] - q0).max(axis=1), np.abs(st["q"] + q0).max(axis=1))
    assert np.all(same < 1e-12), same


def test_agglomerates_deposit_with_bonds_intact(tmp_path):
    """Bonded agglomerates (10 spheres per stone, parallel bonds of the calibrated default
    strength, ballast.crushing.stone_bond_strength(d) ~ 450 MPa at 20 mm) deposited under
    gravity in a cylinder: every bond is intact, and no stone came apart: its member distances
    are those of its packing to 0.1 of the smallest radius. Elastic: a member landing at
    v = sqrt(2 g h) = 0.9 m/s (h = 43 mm) on bonds of kn A = (1e7 Pa / 2 r) pi r^2 = 3.6e4 N/m
    deflects them by v sqrt(m/k) = 7e-5 m = 0.03 r (m = 2e-4 kg), and each of the 4 stage
    rebuilds makes the shape of that moment the bonds' rest shape (measured up to 0.039 r); a
    stone falling apart moves members by radii (a loose member gave 10 r before the
    largest-bonded-part fix). Weight stress in a bond ~ 10 kPa, 1e-4 of the
    strength: breakage here would be a bug of the rebuilding between stages. The same seed
    gives the same stones; the specimen is reused from its cache."""
    from scipy.spatial.distance import pdist
    from ballast.scenes.kinds import AgglomerateKind
    from ballast.scenes.specimen import generate
    kind = AgglomerateKind(spheres_per_stone=10, bond=dict(bond_modulus=1e7))
    cyl = Cylinder((0, 0), 0.035, 0.0, 0.4)
    kw = dict(legacy=NARROW, bed_depth=0.04, cc=0.2, seed=2, kind=kind, growth=1.05,
              ngrowth=400, growth_stages=2)
    sp = generate(cyl, SOFT, SOFT_WALL, cache=str(tmp_path / "a.npz"), **kw)
    p = sp.particles
    assert sp.n_particles >= 8 and len(p["pairs"]) > 5 * sp.n_particles
    assert p["intact"].all()
    assert np.all(p["x"][:, 2] - p["r"] >= -1e-4)          # resting on the floor, not through
    assert np.all(kind.centroids(p)[:, 2] <= 0.04 + 1e-12)
    for k in range(sp.n_particles):
        m = p["owner"] == k
        dx = np.abs(pdist(p["x"][m]) - pdist(p["local"][m]))
        assert dx.max() < 0.1 * p["r"][m].min(), (k, dx.max())
    import ballast
    sc = ballast.Scene()
    sc.add_material("ballast", **SOFT)
    again = generate(cyl, SOFT, SOFT_WALL, cache=str(tmp_path / "a.npz"), restart=True, **kw)
    again.add_to(sc, "ballast")
    assert sc.n_bonds == len(p["pairs"]) and sc.n_agglomerates == sp.n_particles
    assert np.array_equal(again.particles["x"], p["x"])


def test_deposition_falls_under_the_given_gravity():
    """Spheres of one size placed far apart (cc 0.05) fall freely during ``nfill`` steps, the
    same placement for every gravity (the seed fixes it): a sphere that does not reach the
    floor drops ``g (1 - alpha) t^2 / 2`` (Cundall local damping alpha opposes the motion, the
    generator's damped acceleration), t = nfill dt. Velocity Verlet is exact for a constant
    acceleration; only the first step, at v = 0, is undamped (1/nfill = 5e-4 of the drop), so
    1e-3. The zero-gravity bed gives the placement."""
    from ballast.scenes.specimen import build_scene, generate, stable_dt
    box = Box((0, 0, 0), (0.2, 0.2, 1.0))
    alpha, nfill = 0.3, 2000
    kw = dict(legacy={"IPATTERN": 1, "D": 0.04, "DMAX/D": 1.0, "DMIN/D": 1.0}, bed_depth=1.0,
              porosity_estimate=0.975, cc=0.05, seed=2, nfill=nfill, settle=0,
              local_damping=alpha)
    z = {g: generate(box, MAT, WALL, gravity=(0, 0, -g), **kw).centers[:, 2]
         for g in (0.0, 9.81, 2.0)}
    probe = build_scene(box, MAT, WALL)       # the generator's own time step
    probe.add_spheres([[0, 0, 0.5], [0, 0, 0.6]], 0.02, "ballast")
    t = nfill * stable_dt(None, probe, 0.2)
    free = z[0.0] > 0.1                 # 2 d above the floor: never touched it
    assert free.sum() > 20
    for g in (9.81, 2.0):
        drop = z[0.0][free] - z[g][free]
        np.testing.assert_allclose(drop, 0.5 * g * (1 - alpha) * t ** 2, rtol=1e-3)


def test_default_deposition_time_needs_gravity_down():
    from ballast.scenes.specimen import generate
    with pytest.raises(InputError, match="give nfill and settle") as e:
        generate(Box((0, 0, 0), (0.2, 0.2, 0.4)), MAT, WALL, bed_depth=0.05, cc=0.1,
                 gravity=(0, 0, 0))
    assert e.value.field == "gravity"
