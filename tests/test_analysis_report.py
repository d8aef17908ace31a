"""Figures, the PDF report and `ballast report`, on the synthetic runs with known answers,
and the analysis of a real (short) Simulation run.

A figure is checked for what it shows (the fitted coefficients in the legend, the data of
its lines), the report for its pages (counted in the PDF) and its scene summary text.
"""
import re

import numpy as np
import pytest
from matplotlib.figure import Figure

import analysis
from analysis import figures, reporting
from analysis_runs import Column, Sleeper, Stones


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("rep")
    return {"sleeper": Sleeper().make(d / "sleeper.h5"),
            "stones": Stones().make(d / "stones.h5", with_table=True),
            "column": Column().make(d / "column.h5")}


def pdf_pages(path):
    return len(re.findall(rb"/Type\s*/Page[^s]", open(path, "rb").read()))


def test_settlement_and_modulus_figures(runs):
    sl = Sleeper()
    run = analysis.open_run(runs["sleeper"])
    fig = figures.settlement_figure(run)
    assert isinstance(fig, Figure)
    ax = fig.axes[1]
    label = ax.get_legend().get_texts()[1].get_text()
    # S = a + b ln N in mm: a = 2 mm, b = 0.5 mm
    assert "S = 2 + 0.5 ln N [mm]" in label and "R² = 1.0000" in label
    np.testing.assert_allclose(ax.lines[0].get_ydata(), 1e3 * (sl.a + sl.b * np.log(
        np.arange(1, 13))), rtol=1e-9)
    fig = figures.modulus_figure(run)
    c = analysis.settlement.cycles(run)
    np.testing.assert_allclose(fig.axes[0].lines[0].get_ydata(), 1e-6 * c["modulus"].values)


def test_breakage_figures(runs):
    run = analysis.open_run(runs["stones"])
    fig = figures.psd_figure(run)
    assert fig.axes[0].get_title() == "BBI = 0.3667"
    fig = figures.bond_failure_figure(run)
    heights = [p.get_height() for p in fig.axes[1].patches]
    assert heights == [600, 399]
    fig = figures.strain_breakage_figure(run)
    assert fig.axes[0].lines[0].get_ydata()[-1] == pytest.approx(100 * 999 / 1998)


def test_force_chain_and_statistics_figures(runs):
    run = analysis.open_run(runs["column"])
    fig = figures.force_chain_figure(run)
    assert fig.axes[0].get_title() == "force chains (2), frame 1"
    fig = figures.statistics_figure(run)
    assert "12 contacts" in fig.axes[0].get_title()


def test_report_pages_and_summary(runs, tmp_path):
    pages = analysis.report(runs["sleeper"], tmp_path / "s.pdf")
    assert pages[:4] == ["Cover", "Model: materials, particles and walls",
                         "Settlement", "Resilient modulus"]
    assert pdf_pages(tmp_path / "s.pdf") == len(pages) and pages.skipped == []
    text = "\n".join(reporting.scene_summary(runs["sleeper"]))
    # 12 cycles of 2000 steps of 1e-4 s; 16 spheres of r = 20 mm
    assert "Particles: 16 spheres, 0 clumps, 0 bonds" in text
    assert "Time step dt: 0.1 ms" in text and "Simulated time: 0 to 2.4 s" in text
    sleeper = analysis.io.scene(runs["sleeper"])["walls"][1]
    assert reporting.wall_motion(analysis.open_run(runs["sleeper"]), sleeper) == \
        "prescribed sinusoid, amplitude 0.1 mm along +z, 5 Hz, phase 0°"
    pages = analysis.report(runs["stones"], tmp_path / "b.pdf")
    assert {"Bond failures", "Strain and breakage", "Particle size distribution"} <= set(pages)
    assert "could not be made" not in open(tmp_path / "b.pdf", "rb").read().decode("latin1")


def test_cli_report(runs, tmp_path, capsys):
    from ballast.cli import main
    out = tmp_path / "r.pdf"
    assert main(["report", str(runs["column"]), "-o", str(out)]) == 0
    assert pdf_pages(out) == 4 and "Force chains" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "none.h5"), "-o", str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_real_simulation_run(tmp_path):
    """Spheres settled on a floor by `ballast.Simulation`: at the last frame the floor
    contacts carry the weight (sum of their normal forces = m g to 1 %: the 9 upper spheres
    have come down into the hollows by 0.6 s and the vertical balance holds to 1e-12 from
    then on; the spheres still roll slowly, which does not load the floor), the
    coordination number from the file
    equals 2 C / N from the solver's own contact list, and the report is made."""
    ballast = pytest.importorskip("ballast")
    try:
        Simulation = ballast.Simulation
    except ImportError as exc:
        pytest.skip(str(exc))
    scene = ballast.Scene(gravity=(0, 0, -9.81))
    scene.add_material("granite", density=2700.0, normal_stiffness=2e5, restitution=0.5,
                       friction=0.5)
    g = np.array([(x, y) for x in range(3) for y in range(3)], float) * 0.021
    for layer, z in enumerate((0.0105, 0.032)):
        for x, y in g:
            scene.add_sphere(center=(x + 0.003 * layer, y, z + 0.002 * layer), radius=0.01,
                             material="granite")
    scene.add_plane(point=(0, 0, 0), normal=(0, 0, 1), material="granite", name="floor")
    sim = Simulation(scene, seed=2, progress=False)
    w = sim.add(ballast.RunWriter(tmp_path / "run.h5", every=2000, history_every=500))
    sim.run(time=0.6)
    now = sim.contacts()
    w.close()
    run = analysis.open_run(tmp_path / "run.h5")
    c = analysis.frame_contacts(run, -1)
    floor = c["j"].values == -1
    weight = sim.total_mass * 9.81
    assert float(c["normal_force"].values[floor, 2].sum()) == pytest.approx(weight, rel=0.01)
    pairs = int(np.sum(now["j"] >= 0))
    z = analysis.packing.coordination_number(run)
    assert float(z[-1]) == pytest.approx(2 * pairs / 18, rel=1e-12)
    pages = analysis.report(run, tmp_path / "r.pdf")
    assert "Force chains" in pages and pdf_pages(tmp_path / "r.pdf") == len(pages)
