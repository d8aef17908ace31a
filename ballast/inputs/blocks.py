"""The block file: the key blocks of a parameter file, read back by ``restart = .true.``.

A text file (docs/legacy-inputs.md, "The block file"); ``#`` and ``!`` start a comment, blank
lines are skipped:

    blocks KIND N                 header: the word ``blocks``, the kind (sphere, clump or
                                  bonded: the parameter file's ``BLOCKS``) and the number of
                                  sphere lines that follow
    x y z r [block]               N lines: centre [m] (relative to the origin XO YO ZO, as the
                                  structure file's nodes), radius [m], and for clump and bonded
                                  blocks the 1-based number of the block the sphere belongs to

The members of a clump are one rigid body; those of a bonded stone are bonded where their gap
is at most ``GAP_TOLERANCE`` of the smaller radius (`ballast.agglomerate.bonded_pairs`), as a
generated stone is. `write_blocks` writes the file of a generated `Specimen`; `read_blocks`
reads one, each problem an `InputError` with its line.

Example
-------
>>> b = read_blocks_string("blocks clump 3\\n0 0 0 0.01 1\\n0.01 0 0 0.01 1\\n0.1 0 0 0.02 2\\n")
>>> b.kind, b.n_blocks, b.block.tolist()
('clump', 2, [0, 0, 1])
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..materials import _finite
from ._common import parse_integer, parse_real, read_text, strip_comment

__all__ = ["Blocks", "read_blocks", "read_blocks_string", "write_blocks", "GAP_TOLERANCE",
           "BLOCK_KINDS"]

#: the kinds of block file; a specimen's kind name -> the file's word
BLOCK_KINDS = ("sphere", "clump", "bonded")
_FROM_SPECIMEN = {None: "sphere", "sphere": "sphere", "clump": "clump", "agglomerate": "bonded"}
#: bonded members whose gap is at most this fraction of the smaller radius are bonded (the
#: default of `ballast.scenes.kinds.AgglomerateKind`, so a written stone reads back with the
#: bonds it was generated with)
GAP_TOLERANCE = 0.1


@dataclass
class Blocks:
    """A block file's spheres: ``kind``, ``centers`` (N, 3) [m], ``radii`` (N,) [m], ``block``
    (N,) 0-based block of each sphere (None for spheres), ``lines`` (N,) their line numbers,
    ``file`` and ``header_line``."""

    kind: str
    centers: np.ndarray
    radii: np.ndarray
    block: object
    lines: np.ndarray
    file: str
    header_line: int

    @property
    def n(self):
        return len(self.radii)

    @property
    def n_blocks(self):
        return self.n if self.block is None else int(self.block.max()) + 1 if self.n else 0


def read_blocks_string(text, source="<string>"):
    """Parse the text of a block file; see `read_blocks`."""
    header, rows = None, []
    for no, raw in enumerate(text.splitlines(), start=1):
        content = strip_comment(raw, "#!").strip()
        if not content:
            continue
        words = content.split()
        if header is None:
            if words[0].lower() != "blocks" or len(words) != 3:
                raise InputError(f"expected the header 'blocks KIND N' (KIND one of "
                                 f"{', '.join(BLOCK_KINDS)}), got {content!r}", source, no,
                                 "header")
            kind = words[1].lower()
            if kind not in BLOCK_KINDS:
                raise InputError(f"unknown block kind {words[1]!r} (expected one of "
                                 f"{', '.join(BLOCK_KINDS)})", source, no, "kind")
            n = parse_integer(words[2], source, no, "N")
            if n < 1:
                raise InputError(f"expected at least one sphere, got N = {n}", source, no, "N")
            header = (kind, n, no)
            continue
        kind = header[0]
        want = 4 if kind == "sphere" else 5
        if len(words) != want:
            what = ("x y z r" if kind == "sphere" else "x y z r block")
            raise InputError(f"expected {want} values ({what}) for a {kind} block file, got "
                             f"{len(words)}: {content!r}", source, no, "sphere")
        x = [parse_real(w, source, no, f) for w, f in zip(words[:4], ("x", "y", "z", "r"))]
        # the gatekeeper's magnitudes, at this line
        for c, (val, f) in enumerate(zip(x, ("x", "y", "z", "r"))):
            _finite(val, f, kind="length" if c == 3 else "coordinate", file=source, line=no)
        if not x[3] > 0:
            raise InputError(f"expected a positive radius [m], got {words[3]!r}", source, no,
                             "r")
        b = parse_integer(words[4], source, no, "block") if kind != "sphere" else 0
        if b < 1 and kind != "sphere":
            raise InputError(f"block numbers start at 1, got {b}", source, no, "block")
        rows.append((x, b, no))
    if header is None:
        raise InputError("the file is empty: expected the header 'blocks KIND N'", source, None,
                         "header")
    kind, n, hline = header
    if len(rows) != n:
        raise InputError(f"the header declares {n} spheres, the file has {len(rows)}", source,
                         rows[-1][2] if len(rows) > n else hline, "N")
    xr = np.array([r[0] for r in rows], float)
    lines = np.array([r[2] for r in rows], np.int64)
    block = None
    if kind != "sphere":
        ids = np.array([r[1] for r in rows], np.int64)
        used = np.unique(ids)
        if len(used) != used[-1]:
            missing = sorted(set(range(1, int(used[-1]) + 1)) - set(used.tolist()))[0]
            raise InputError(f"blocks are numbered 1..{used[-1]} but block {missing} has no "
                             "sphere", source, hline, "block")
        block = ids - 1
    return Blocks(kind, xr[:, :3], xr[:, 3], block, lines, source, hline)


def read_blocks(path):
    """Read a block file; returns `Blocks`. Errors (each an `InputError` with its line): no
    header or a malformed one, an unknown kind, a wrong number of values on a line, an
    unreadable or non-finite number, a radius <= 0, a block number < 1 or one left out, and a
    count that differs from the header's."""
    return read_blocks_string(read_text(path, "block file", field="file"), str(path))


def check_members(blocks):
    """Refuse a bonded stone with a member that no chain of bonds joins to the rest (it would
    fall out of the stone): `InputError` at the member's line."""
    if blocks.kind != "bonded":
        return
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from ..agglomerate import bonded_pairs
    for k in range(blocks.n_blocks):
        m = np.flatnonzero(blocks.block == k)
        if len(m) < 2:
            continue
        p = bonded_pairs(blocks.centers[m], blocks.radii[m], GAP_TOLERANCE)
        g = coo_matrix((np.ones(len(p)), (p[:, 0], p[:, 1])), shape=(len(m), len(m)))
        nc, lab = connected_components(g, directed=False)
        if nc > 1:
            loose = m[lab != np.argmax(np.bincount(lab))][0]
            raise InputError(f"sphere of stone {k + 1} is not bonded to the rest of its stone "
                             f"(bonds join members whose gap is at most {GAP_TOLERANCE:g} of "
                             "the smaller radius)", blocks.file, int(blocks.lines[loose]),
                             "block")


def write_blocks(path, specimen, origin=(0.0, 0.0, 0.0)):
    """Write the block file of a generated `Specimen` (spheres, clumps or agglomerates) to
    ``path``; coordinates are written relative to ``origin`` [m] (the parameter file's ``XO YO
    ZO``), with 17 significant digits so that they read back bit for bit. Returns the path."""
    kind = _FROM_SPECIMEN[getattr(specimen.kind, "name", None)]
    x = np.asarray(specimen.centers, float) - np.asarray(origin, float)
    r = np.asarray(specimen.radii, float)
    block = None
    if kind == "clump":
        st = specimen.particles
        per = [len(specimen.kind.templates[int(t)].radii) for t in st["template"]]
        block = np.repeat(np.arange(len(per)), per)
    elif kind == "bonded":
        block = np.asarray(specimen.particles["owner"], np.int64)
    with open(path, "w") as f:
        f.write("# BallastDEM block file (docs/legacy-inputs.md): x y z r [m]"
                + ("" if block is None else " and the 1-based block of each sphere") + "\n")
        f.write(f"blocks {kind} {len(r)}\n")
        for k in range(len(r)):
            f.write(" ".join(f"{v:.17g}" for v in (*x[k], r[k]))
                    + ("" if block is None else f" {block[k] + 1}") + "\n")
    return path
