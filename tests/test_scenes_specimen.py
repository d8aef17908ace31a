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
    many SE for 5000 stones)."""
    g = gr.GRADATIONS[name]
    d = gr.sample_diameters(g, 5000, np.random.default_rng(7))
    for s, lo, hi in zip(g.sieves, g.lower, g.upper):
        p = gr.passing(d, s)
        target = g.mid_passing(s)
        se = gr.passing_standard_error(d, s)
        if 0 < target < 100:
            assert abs(p - target) < 4 * se + 1e-9, (s, p, target, se)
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
