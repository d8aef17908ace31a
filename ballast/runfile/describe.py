"""`describe`: a human-readable summary of a run file (what ``ballast info`` prints)."""
from __future__ import annotations

import os

from .checkpoint import latest_slot
from .errors import RunFileError
from .opening import (as_scalar, as_str, complete_counts, damaged, open_h5, read_array)
from .schema import CHECKPOINT_SLOTS, READ_KWARGS, SCHEMA, SCHEMA_VERSION
from .writer_state import write_state


def _size(nbytes):
    for unit in ("B", "KiB", "MiB", "GiB"):
        if nbytes < 1024 or unit == "GiB":
            return f"{nbytes:.0f} {unit}" if unit == "B" else f"{nbytes:.1f} {unit}"
        nbytes /= 1024


def _format_lines(path):
    """Groups and variables actually in the file: dims (sizes) and units."""
    import h5netcdf
    lines = []
    with h5netcdf.File(os.fspath(path), "r", **READ_KWARGS) as f:
        def walk(g, name):
            if name == "/checkpoint/" + CHECKPOINT_SLOTS[1]:
                lines.append(f"  {name}   same variables as /checkpoint/{CHECKPOINT_SLOTS[0]}")
                return
            dims = ", ".join(f"{d}={g.dimensions[d].size}"
                             f"{' (unlimited)' if g.dimensions[d].isunlimited() else ''}"
                             for d in g.dimensions)
            lines.append(f"  {name}" + (f"   dims: {dims}" if dims else ""))
            for key, v in g.variables.items():
                dt = "string" if v.dtype == object or v.dtype.kind in "OSU" else str(v.dtype)
                lines.append(f"    {key}({', '.join(v.dimensions)}) {dt} "
                             f"[{as_str(v.attrs.get('units', '?'))}]")
            for sub in g.groups.values():
                walk(sub, "/" + sub.name.strip("/"))
        walk(f, "/")
    return lines


def describe(path):
    """A human-readable summary of a run file (``ballast info``); works while it is written."""
    path = os.fspath(path)
    try:
        return _describe(path)
    except RunFileError:
        raise
    except (OSError, RuntimeError, KeyError, ValueError, IndexError) as exc:
        raise damaged(path, "its frames, history or checkpoint", exc) from None


def _describe(path):
    with open_h5(path) as f:     # first: clear errors for a missing or foreign file
        _, detail = write_state(path, f)
        a = {k: as_scalar(v) for k, v in f.attrs.items() if k != "scene"}
        t = read_array(f["time"])
        counts = complete_counts(f)
        n = counts["frame"]
        steps = read_array(f["step"], slice(0, n))
        ns, nw = f["radius"].shape[0], f["wall_name"].shape[0]
        nb, nbond = f["orientation"].shape[1], f["bond_intact"].shape[1]
        walls = [as_str(w) for w in read_array(f["wall_name"])]
        per_frame = read_array(f["contacts/frame_count"], slice(0, n))
        recorded = int(as_scalar(f["contacts"].attrs.get("recorded", 1)))
        ht = read_array(f["history/time"])
        nh, ne = counts["sample"], counts["event"]
        sg, ck = latest_slot(f)
        if sg is not None:
            ck_time, ck_frame = float(sg["time"][()]), int(sg["frame_index"][()])
    lines = [f"run file {path} ({_size(os.path.getsize(path))})",
             f"  schema {a['schema']} version {a['schema_version']}, written by BallastDEM "
             f"{a.get('version', '?')}",
             f"  state: {detail}"]
    if n:
        lines.append(f"  frames: {n}, step {int(steps[0])} .. {int(steps[-1])}, time "
                     f"{t[0]:.6g} .. {t[n - 1]:.6g} s, every {a.get('frame_every', '?')} steps"
                     + (f" ({len(t) - n} incomplete)" if len(t) > n else ""))
    else:
        lines.append("  frames: 0")
    lines.append(f"  spheres: {ns}, bodies: {nb}, bonds: {nbond}")
    lines.append(f"  walls: {nw}" + (f" ({', '.join(walls)})" if walls else ""))
    if not recorded:
        lines.append("  contacts: not recorded")
    elif n:
        lines.append(f"  contacts per frame: min {int(per_frame.min())}, mean "
                     f"{per_frame.mean():.1f}, max {int(per_frame.max())}")
    if nh:
        lines.append(f"  history: {nh} samples, time {ht[0]:.6g} .. {ht[nh - 1]:.6g} s, every "
                     f"{a.get('history_every', '?')} steps")
    else:
        lines.append("  history: 0 samples")
    lines.append(f"  events: {ne} bond breaks")
    lines.append(f"  checkpoint: step {ck} (time {ck_time:.6g} s, frame {ck_frame})"
                 if ck >= 0 else "  checkpoint: none")
    lines.append(f"  seed {a.get('seed', '?')}, dt {float(a.get('dt', float('nan'))):.6g} s, "
                 f"units {a.get('units', '?')}")
    lines.append(f"format ({SCHEMA} v{SCHEMA_VERSION}, see docs/run-file.md; every variable has "
                 "a 'units' attribute; read with swmr=True):")
    lines += _format_lines(path)
    return "\n".join(lines)
