"""Summary statistics of a frame for the statistics overlay (option 15 of docs/display.md).

`frame_statistics` returns a plain dict (SI units; keys name the unit) and
`format_statistics` the monospaced table drawn in the upper right corner.
"""
from __future__ import annotations

import numpy as np


def frame_statistics(renderer, fr, mask):
    """Statistics of frame ``fr`` as drawn by ``renderer`` (``mask``: spheres shown)."""
    run = renderer.run
    speed = np.linalg.norm(fr.velocity, axis=1)
    d = 2.0 * run.radius
    c = fr.contacts
    pp = c["j"] >= 0
    fn = np.linalg.norm(c["normal_force"], axis=1) if len(c["i"]) else np.zeros(0)
    out = {
        "frame": fr.index, "step": fr.step, "time [s]": fr.time,
        "spheres": run.n_spheres, "spheres shown": int(mask.sum()),
        "speed mean [m/s]": float(speed.mean()) if len(speed) else 0.0,
        "speed max [m/s]": float(speed.max()) if len(speed) else 0.0,
        "diameter min [m]": float(d.min()) if len(d) else 0.0,
        "diameter mean [m]": float(d.mean()) if len(d) else 0.0,
        "diameter max [m]": float(d.max()) if len(d) else 0.0,
        "contacts": int(len(c["i"])), "sphere-sphere contacts": int(pp.sum()),
        "normal force mean [N]": float(fn.mean()) if len(fn) else 0.0,
        "normal force max [N]": float(fn.max()) if len(fn) else 0.0,
    }
    if getattr(renderer, "reference", None) is not None:
        from ..displacement import displacement_magnitude
        u = displacement_magnitude(fr.position, renderer.reference)
        out["displacement from frame"] = int(renderer.reference_index)
        out["displacement mean [m]"] = float(u.mean()) if len(u) else 0.0
        out["displacement max [m]"] = float(u.max()) if len(u) else 0.0
    if len(fr.bond_intact):
        out["bonds intact"] = int(fr.bond_intact.sum())
        out["bonds"] = int(len(fr.bond_intact))
    if renderer.o.color_by == "blocks" or len(fr.bond_intact) or (run.body_of >= 0).any():
        out["fragments"] = int(len(np.unique(renderer.fragment_labels(fr))))
    if renderer.o.chains != "off" and hasattr(renderer, "chain_count"):
        out["chains"] = renderer.chain_count
        out["chain threshold [N]"] = renderer.chain_threshold_used
    return out


def format_statistics(s):
    rows = [("frame", f"{s['frame']}  step {s['step']}"),
            ("time", f"{s['time [s]']:.6g} s"),
            ("spheres", f"{s['spheres']} ({s['spheres shown']} shown)"),
            ("speed", f"mean {s['speed mean [m/s]']:.3g}  max {s['speed max [m/s]']:.3g} m/s"),
            ("diameter", f"{s['diameter min [m]']:.3g} .. {s['diameter max [m]']:.3g} m"
                         f" (mean {s['diameter mean [m]']:.3g})"),
            ("contacts", f"{s['contacts']} ({s['sphere-sphere contacts']} sphere-sphere)"),
            ("force", f"|Fn| mean {s['normal force mean [N]']:.3g}  max "
                     f"{s['normal force max [N]']:.3g} N")]
    if "displacement from frame" in s:
        from ..displacement import magnitude_unit
        unit, f = magnitude_unit(s["displacement max [m]"])
        rows.append(("displacement", f"mean {s['displacement mean [m]'] * f:.3g}  max "
                                     f"{s['displacement max [m]'] * f:.3g} {unit} since frame "
                                     f"{s['displacement from frame']}"))
    if "bonds" in s:
        rows.append(("bonds", f"{s['bonds intact']}/{s['bonds']} intact"))
    if "fragments" in s:
        rows.append(("fragments", f"{s['fragments']}"))
    if "chains" in s:
        rows.append(("chains", f"{s['chains']} above {s['chain threshold [N]']:.3g} N"))
    w = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{w}} {v}" for k, v in rows)
