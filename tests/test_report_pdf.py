"""The PDF report read back as a reader gets it (pypdf): one page size, page numbers,
numbered captions, units in the table headers, the pages a run's content calls for, and the
exit status of ``ballast report`` when a page that was asked for cannot be made.

The runs are the synthetic ones of `analysis_runs` (known answers): the cyclic sleeper
(S = a + b ln N with a = 2 mm, b = 0.5 mm; load F0 + F1 (1 - cos 2 pi f t)/2, F1 = 20 kN),
here with a ``cyclic_test`` attribute (a force servo's run) and stopped half-way through
cycle 12; a platen crushing record (peak K (6 - 2) mm / area = 800 kPa, as in
test_analysis_crushing); the column of spheres (no test, no bonds).
"""
import json
import re

import h5py
import numpy as np
import pytest

pypdf = pytest.importorskip("pypdf")

import analysis                                           # noqa: E402
from analysis import reporting                            # noqa: E402
from analysis_runs import Column, Sleeper, write          # noqa: E402
from fakesim import FakeSim                               # noqa: E402

#: A4 and letter [pt]: 210 x 297 mm and 8.5 x 11 in; matplotlib writes the size to 0.01 in
#: (8.27 x 11.69 in), so 0.8 pt
A4, LETTER, PT_TOL = (595.28, 841.89), (612.0, 792.0), 0.8

V, K, US, UP, H0, AREA, DT = 0.1, 1e6, 2e-3, 6e-3, 0.1, 5e-3, 1e-4
SERVO = {"sleeper_wall": "sleeper", "program": {"type": "sinusoid", "mean": 11e3,
                                                 "amplitude": 10e3, "frequency": 5.0},
         "frequency": 5.0, "t0": 0.0, "cycles": 12, "sleeper_area": 0.05, "bed_depth": 0.3}


def _crush(path):
    def force(u):
        rise, fall = K * (u - US), K * (UP - US) - 2 * K * (u - UP)
        return np.where(u < US, 0.0, np.where(u <= UP, rise, np.maximum(fall, 0.0)))

    disp = lambda s_, k: [[0, 0, 0], [0, 0, -V * k * DT]]                    # noqa: E731
    wf = lambda s_, k: [[0, 0, 0], [0, 0, float(force(V * k * DT))]]         # noqa: E731
    import ballast
    sim = FakeSim(n_walls=1, dt=DT, script={"wall_displacement": disp, "wall_force": wf,
                                             "wall_position": disp})
    sim.scene.add_plane(point=(0, 0, 0.1), normal=(0, 0, -1), material="steel",
                        name="platen", motion=ballast.scene.ConstantVelocity((0, 0, -V)))
    write(sim, path, 1000, every=500, history_every=10)
    with h5py.File(path, "a") as f:
        f.attrs["crushing_test"] = json.dumps(dict(platen="platen", height=H0, area=AREA,
                                                   seat_displacement=US, strain_rate=V / H0))
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("pdf")
    servo = Sleeper().make(d / "servo.h5", cycles=11.5)
    with h5py.File(servo, "a") as f:
        f.attrs["cyclic_test"] = json.dumps(SERVO)
    return {"servo": servo, "crush": _crush(d / "crush.h5"),
            "column": Column().make(d / "column.h5")}


@pytest.fixture(scope="module")
def made(runs, tmp_path_factory):
    """Each run's report (A4): (Report, [page texts], reader)."""
    d = tmp_path_factory.mktemp("made")
    out = {}
    for name in ("servo", "crush", "column"):
        path = d / f"{name}.pdf"
        rep = analysis.report(runs[name], path)
        reader = pypdf.PdfReader(path)
        out[name] = (rep, [p.extract_text() for p in reader.pages], reader)
    return out


def test_one_page_size(made):
    """A4 by default (letter: test_cli_exit_status_and_keep_going)."""
    for name, (rep, texts, reader) in made.items():
        want = A4
        sizes = {(round(float(p.mediabox.width), 2), round(float(p.mediabox.height), 2))
                 for p in reader.pages}
        assert len(sizes) == 1, (name, sizes)
        (w, h), = sizes
        assert w == pytest.approx(want[0], abs=PT_TOL) and h == pytest.approx(want[1], abs=PT_TOL)
        assert len(reader.pages) == len(rep)


def test_page_numbers_and_numbered_captions(made):
    """Every page says "page k of n"; figure captions run 1, 2, ... in page order, one on each
    page that draws a figure (its axes labels are on the page), and so do table captions."""
    figure_pages = {"Settlement", "Resilient modulus", "Crushing", "Force chains",
                    "Statistics", "Bond failures", "Strain and breakage",
                    "Particle size distribution"}
    for name, (rep, texts, _) in made.items():
        n = len(texts)
        figs, tables = [], []
        for k, (title, text) in enumerate(zip(rep, texts), start=1):
            assert f"page {k} of {n}" in text, (name, k)
            assert title in text.splitlines() or (title == "Cover" and
                                                  "BallastDEM run report" in text)
            found = [int(x) for x in re.findall(r"Figure (\d+)\. ", text)]
            if title in figure_pages and (title != "Statistics" or "f / <f>" in text):
                assert len(found) == 1, (name, title)
            else:
                assert found == [], (name, title)
            figs += found
            tables += [int(x) for x in re.findall(r"Table (\d+)\. ", text)]
        assert figs == list(range(1, len(figs) + 1)) and figs
        assert sorted(set(tables)) == list(range(1, max(tables) + 1))
        # the cover's contents: each page number leads to the page of that title
        contents = texts[0].split("Contents", 1)[1]
        listed = re.findall(r"^(\d+) (\S.*)$", contents, re.M)
        assert [t for _, t in listed] == [t for t in rep if not t.endswith("(continued)")]
        for k, title in listed:
            assert title in texts[int(k) - 1].splitlines() or title == "Cover"


def test_cover_identity(made, runs):
    text = made["servo"][1][0]
    assert "cyclic test: a sleeper on a ballast box driven by a force servo" in text
    assert "servo.h5" in text and "BallastDEM" in text and analysis.__version__ in text
    # 11.5 cycles of 2000 steps at dt = 1e-4 s; 16 spheres, no clumps, no bonds
    assert "0 to 2.3 s" in text and "0 to 23000" in text and "0.1 ms" in text
    assert "16 spheres, 0 clumps, 0 bonds" in text
    created = h5py.File(runs["servo"], "r").attrs["created"][:10]
    assert created in text


def page(made, name, *titles):
    """The text of the pages of ``made[name]`` with these titles."""
    rep, texts, _ = made[name]
    return "\n".join(t for title, t in zip(rep, texts) if title in titles)


def test_units_in_table_headers(made):
    model = page(made, "servo", "Model: materials, particles and walls")
    # materials of FakeSim: granite 2700 kg/m3, E = 1 GPa; steel 7800 kg/m3, E = 200 GPa
    assert re.search(r"density \[kg/m³\]\s+2700\s+7800", model)
    assert re.search(r"Young's modulus E \[MPa\]\s+1000\s+200000", model)
    assert "normal stiffness k_n [kN/mm]" in model and "radius min" in model
    assert "[mm]" in model and "[kN]" in model and "threads" not in model
    assert "{" not in model                      # no raw JSON
    # the walls as they moved: the servoed sleeper with its target, the floor fixed
    assert "force-servoed: sinusoidal load, mean 11 kN, amplitude 10 kN, 5 Hz" in \
        " ".join(model.split())
    test = page(made, "servo", "Test parameters")
    # sleeper_area 0.05 m^2, bed_depth 0.3 m -> 300 mm, the program in kN
    assert re.search(r"sleeper footprint, width x length\s+0\.05\s+m²", test)
    assert re.search(r"bed depth under the sleeper[^\n]*\s+floor\s+300\s+mm", test)
    assert "sinusoidal load, mean 11 kN, amplitude 10 kN, 5 Hz" in " ".join(test.split())
    assert "{" not in test
    cyc = page(made, "servo", "Settlement", "Resilient modulus")
    for head in ("a [mm]", "b [mm]", "settlement [mm]", "s_r [mm]", "dF [kN]",
                 "E_r [MPa]", "[kN/mm]"):
        assert head in cyc, head
    # S = a + b ln N fitted to the 11 complete cycles: a = 2 mm, b = 0.5 mm, R² = 1; after
    # cycle 11: 2 + 0.5 ln 11 = 3.199 mm
    assert re.search(r"S = a \+ b ln N\s+2\s+0\.5\s+1\s+\S+\s+11\n", cyc)
    assert re.search(r"\n11 [\d.]+ 3\.199 ", cyc)
    # the crushing page: peak K (6 - 2) mm / area = 800 kPa at strain 4 %
    crush = page(made, "crush", "Crushing")
    assert re.search(r"peak axial stress\s+800\s+kPa", crush)
    assert re.search(r"strain at the peak\s+4\s+%", crush)


def test_incomplete_cycle_marked(made, runs):
    c = analysis.settlement.cycles(runs["servo"])
    assert list(c["complete"].values) == [True] * 11 + [False]
    text = "\n".join(made["servo"][1])
    assert "1 of 12 cycles are incomplete" in text
    rows = [ln for ln in text.splitlines() if re.match(r"\d+ .*(yes|INCOMPLETE)$", ln)]
    assert len(rows) == 12 and rows[-1].startswith("12 ") and rows[-1].endswith("INCOMPLETE")
    assert all(r.endswith("yes") for r in rows[:-1])


def test_pages_chosen_by_content(made):
    servo, crush, column = (set(made[k][0]) for k in ("servo", "crush", "column"))
    cyclic = {"Settlement", "Resilient modulus"}
    breakage = {"Bond failures", "Strain and breakage", "Particle size distribution"}
    assert cyclic <= servo and "Crushing" not in servo and not breakage & servo
    assert "Crushing" in crush and not cyclic & crush and not breakage & crush
    assert not (cyclic | breakage | {"Crushing"}) & column
    assert {"Cover", "Model: materials, particles and walls", "Force chains",
            "Statistics"} <= column
    # the registry: one builder per test attribute of the schema
    from ballast.runfile import TEST_ATTRIBUTES
    assert set(reporting.TEST_PAGES) <= set(TEST_ATTRIBUTES) | {"triaxial_test"}
    assert {"cyclic_test", "crushing_test"} <= set(reporting.TEST_PAGES)


def test_options_that_do_not_fit(runs, tmp_path):
    with pytest.raises(reporting.ReportError, match=r"--wall.*walls are: floor, sleeper") as e:
        analysis.report(runs["servo"], tmp_path / "a.pdf", wall="nosuch")
    assert e.value.option == "wall" and not (tmp_path / "a.pdf").exists()
    with pytest.raises(reporting.ReportError, match="--frequency.*no cyclic loading"):
        analysis.report(runs["crush"], tmp_path / "b.pdf", frequency=5.0)
    with pytest.raises(reporting.ReportError, match="--frame.*3 complete frames"):
        analysis.report(runs["crush"], tmp_path / "b.pdf", frame=7)
    with pytest.raises(reporting.ReportError, match="--page-size"):
        analysis.report(runs["crush"], tmp_path / "b.pdf", page_size="a5")


def test_cli_exit_status_and_keep_going(runs, tmp_path, capsys):
    from ballast.cli import main
    out = tmp_path / "r.pdf"
    assert main(["report", str(runs["servo"]), "-o", str(out), "--wall", "nosuch"]) == 2
    err = capsys.readouterr().err
    assert "--wall" in err and "floor, sleeper" in err and not out.exists()
    assert main(["report", str(runs["servo"]), "-o", str(out), "--wall", "nosuch",
                 "--keep-going", "--page-size", "letter"]) == 2
    err = capsys.readouterr().err
    assert "skipped Settlement and resilient modulus" in err and out.exists()
    reader = pypdf.PdfReader(out)
    texts = [p.extract_text() for p in reader.pages]
    lines = {ln for t in texts for ln in t.splitlines()}
    assert not {"Settlement", "Resilient modulus"} & lines and "Statistics" in lines
    assert "Left out" in texts[0] and "nosuch" in texts[0]
    sizes = {(float(p.mediabox.width), float(p.mediabox.height)) for p in reader.pages}
    assert len(sizes) == 1
    (w, h), = sizes
    assert w == pytest.approx(LETTER[0], abs=PT_TOL) and h == pytest.approx(LETTER[1], abs=PT_TOL)
