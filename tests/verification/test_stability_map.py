"""The default time-step rule lies inside the stable region of the stability map.

A reduced map (benchmarks/stability_map.py has the full one, docs/stability.md the chart):
the largest stable dt is bisected (to 2 %) on the blow-up criterion of `ballast.stability_map`
for a single resting contact, a column of 8 spheres in a tube and a settled packing of 64
spheres: the linear law (columns e = 0.5 and 0.9 with rns = 1 and 2; the packing at e = 0.1,
rns = 0.5, the smallest margin of the full map) and Hertz-Mindlin (e = 0.5).
"""
import math

import pytest

from ballast.stability_map import Configuration, threshold

#: the stated safety factor: the rule's dt is at least this many times below every threshold
#: of the map (full map, docs/stability.md: smallest margin 4.56, the linear packing at e = 0.1,
#: rns = 0.5; bisection to 2 %)
SAFETY_FACTOR = 4.0


def test_single_contact_threshold_is_the_verlet_limit():
    # one persistent contact: the measured threshold must be the rule's own single-contact
    # limit 2 (sqrt(1 + z^2) - z)/w of its governing (tangential) mode, TS-2/TS-3, to the 2 %
    # of the bisection (plus 1 % for the finite run length)
    for rns in (1.0, 2.0):
        r = threshold("single", "linear", 0.5, rns)
        assert r["dt_star"] / r["dt_crit"] == pytest.approx(1.0, abs=0.03)


@pytest.mark.parametrize("kind,law,e,rns", [
    ("single", "hertz", 0.5, 1.0),
    ("column", "linear", 0.5, 1.0), ("column", "linear", 0.9, 2.0), ("column", "hertz", 0.5, 1.0),
    ("packing", "linear", 0.1, 0.5), ("packing", "hertz", 0.5, 1.0)])
def test_default_rule_is_inside_the_safe_region(kind, law, e, rns):
    r = threshold(kind, law, e, rns, steps=1500)
    assert not r["unstable_at_rule"]
    assert r["margin"] >= SAFETY_FACTOR, r
    # the map's thresholds lie below the single-contact limit (chains and packings have higher
    # frequencies, O'Sullivan & Bray 2004); `ballast check` reports the margin to 0.45 of it
    if kind != "single":
        assert r["dt_star"] <= r["dt_crit"] * 1.03


def test_blow_up_criterion_separates_stable_from_unstable():
    # the criterion itself: at 0.9 x the single-contact limit a resting sphere stays bounded,
    # at 1.1 x its kick grows past the factor (TS-1: geometric growth above the limit)
    cfg = Configuration("single", "linear", 0.5, 1.0)
    ok, ratio = cfg.trial(0.9 * cfg.dt_crit)
    assert ok and ratio < 2
    ok, ratio = cfg.trial(1.1 * cfg.dt_crit)
    assert not ok and (ratio > 100 or math.isinf(ratio))
