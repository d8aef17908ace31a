"""Help texts and messages point only at what is in the repository (issue 18 part 5): no
"DESIGN.md", no "manual 1.5" or "sec. 6" of documents a user does not have, no folder outside
the repo (``shared/``), and every ``*.md`` file they name exists. Checked on the real help of
every ``ballast`` subcommand (argparse renders it, with the texts built at run time), on
the string literals of every message in ballast/ and analysis/ (``raise``, ``print``,
``warnings.warn``, argparse's ``help=``/``description=``), and on every docstring (the Sphinx
API pages render them) and comment there: a source is cited by its authors, year and journal
or by a page of docs/, never by a note outside the repository (``../shared/reference/...``,
``ballast.md 5.3``, ``dem-triaxial.md``)."""
import ast
import io
import pathlib
import re
import tokenize

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: references to documents that are not in the repository
FOREIGN = re.compile(r"DESIGN\.md|\bmanual\s+\d|\bsec\.\s*\d|shared/|verification\.md")
MD = re.compile(r"[\w./-]*\w\.md\b")


def _problems(text):
    out = [m.group(0) for m in FOREIGN.finditer(text)]
    for m in MD.finditer(text):
        name = m.group(0)
        # an absolute path or one climbing out of the repo is outside it even where it exists
        outside = name.startswith("/") or ".." in pathlib.PurePath(name).parts
        if outside or not ((ROOT / name).is_file() or (ROOT / "docs" / name).is_file()):
            out.append(name)
    return out


def test_the_scan_finds_what_it_should():
    assert sorted(_problems("see DESIGN.md sec. 6 and [option 1, manual 3.2.1]")) == [
        "DESIGN.md", "DESIGN.md", "manual 3", "sec. 6"]
    assert _problems("docs/display.md option 3, docs/run-file.md, run-file.md") == []
    assert _problems("docs/nosuch.md") == ["docs/nosuch.md"]
    assert _problems("(../shared/reference/ballast.md 3.5; dem-triaxial.md 1)") == [
        "shared/", "../shared/reference/ballast.md", "dem-triaxial.md"]
    assert _problems("(/work/shared/reference/verification.md 7.2)") == [
        "shared/", "verification.md", "/work/shared/reference/verification.md"]
    assert _problems("Indraratna, Lackenby & Christie 2005, *Geotechnique* 55(4):325-328; "
                     "docs/clumps.md") == []


def test_every_subcommand_help():
    from ballast.cli import parser
    p = parser()
    sub = next(a for a in p._actions if a.__class__.__name__ == "_SubParsersAction")
    assert {"run", "info", "check", "sweep", "demo", "study", "report", "snapshot",
            "animate"} <= set(sub.choices)
    bad = {name: _problems(sp.format_help()) for name, sp in sub.choices.items()}
    bad["ballast"] = _problems(p.format_help())
    assert not {k: v for k, v in bad.items() if v}, bad


def _message_strings(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.Raise) and node.exc is not None:
            parts = [node.exc]
        elif isinstance(node, ast.Call):
            fn = getattr(node.func, "attr", getattr(node.func, "id", ""))
            parts = [node] if fn in ("print", "warn", "add_argument", "add_parser",
                                     "ArgumentParser", "add_argument_group", "error") else []
            parts += [kw.value for kw in node.keywords
                      if kw.arg in ("help", "description", "epilog")]
        else:
            continue
        for part in parts:
            for n in ast.walk(part):
                if isinstance(n, ast.Constant) and isinstance(n.value, str):
                    yield node.lineno, n.value


def test_every_message_literal():
    bad = []
    for pkg in ("ballast", "analysis"):
        for f in sorted((ROOT / pkg).rglob("*.py")):
            for line, text in _message_strings(ast.parse(f.read_text())):
                for p in _problems(text):
                    bad.append(f"{f.relative_to(ROOT)}:{line}: {p!r} in {text[:80]!r}")
    assert not bad, "\n".join(bad)


def _docs_and_comments(source):
    """(line, text) of every docstring (module, class, function) and every comment."""
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            doc = ast.get_docstring(node, clean=False)
            if doc:
                yield getattr(node, "lineno", 1), doc
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            yield tok.start[0], tok.string


def test_the_docstring_scan_reads_docstrings_and_comments():
    src = ('"""Module (ballast.md 5.3)."""\n'
           'def f():\n    """See DESIGN.md."""\n    return 1  # as in dem-triaxial.md 1\n')
    found = [(line, p) for line, text in _docs_and_comments(src) for p in _problems(text)]
    # DESIGN.md twice: a foreign name, and a .md file not in the repo
    assert sorted(found) == [(1, "ballast.md"), (2, "DESIGN.md"), (2, "DESIGN.md"),
                             (4, "dem-triaxial.md")]


def test_every_docstring_and_comment():
    bad = []
    for pkg in ("ballast", "analysis"):
        for f in sorted((ROOT / pkg).rglob("*.py")):
            for line, text in _docs_and_comments(f.read_text()):
                for p in _problems(text):
                    bad.append(f"{f.relative_to(ROOT)}:{line}: {p!r}")
    assert not bad, "\n".join(bad)
