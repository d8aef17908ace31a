"""The study files in examples/ parse, name known gradations, load programs and builders'
arguments, and the demo study equals examples/cyclic_box.toml (so `ballast demo` runs the
documented scene)."""
import copy
import inspect
import os

import pytest

from ballast.scenes import cyclic_box as cb
from ballast.scenes.gradation import get_gradation
from ballast.scenes.specimen import generate
from ballast.scenes.study import COMPACTION_KEYS, DEMO, box_defaults, read_study

HERE = os.path.join(os.path.dirname(__file__), "..", "examples")


@pytest.mark.parametrize("name", ["cyclic_box.toml", "cyclic_box_soft.toml",
                                  "sand_penetration.toml", "crushing.toml"])
def test_study_files_are_complete(name):
    st = read_study(os.path.join(HERE, name))
    sp = dict(st["specimen"])
    sp.pop("region")
    for old, new in {"GROWTH": "growth", "NGROWTH": "ngrowth", "NFILL": "nfill"}.items():
        if old in sp:
            sp[new] = sp.pop(old)
    if any(k in sp for k in COMPACTION_KEYS):              # the calibrated box's bed
        inspect.signature(cb.compacted_bed).bind(None, None, None, **sp)
    else:
        inspect.signature(generate).bind(None, None, **sp)   # every key is an argument
    get_gradation(sp["gradation"])
    if st["study"]["type"] != "crushing":
        prog = cb.load_from_dict(st["load"])
        inspect.signature(cb.build).bind(None, None, None, prog, **st["test"])
    else:
        from ballast.scenes import crushing
        inspect.signature(crushing.run).bind(None, None, None, None, **st["crushing"])
        if "level" in st:
            inspect.signature(crushing.level).bind(None, None, None, **st["level"])
    for m in st["materials"].values():
        assert m["density"] > 0


def test_demo_is_the_cyclic_box_example():
    st = read_study(os.path.join(HERE, "cyclic_box.toml"))
    demo = box_defaults(copy.deepcopy(DEMO))          # as run_study fills it in
    assert st["materials"] == demo["materials"]
    assert st["load"] == DEMO["load"] and st["test"] == DEMO["test"]
    sp = dict(st["specimen"])
    for k in ("GROWTH", "NGROWTH", "cache"):
        sp.pop(k, None)
    d = dict(demo["specimen"])
    d.pop("cache")
    assert sp == d
