"""Test-description attributes: the JSON root attributes a scene adds after its run.

Their names and keys are in `ballast.runfile.schema.TEST_ATTRIBUTES` (documented in
docs/run-file.md, "Test descriptions"); a scene writes one with `write_test_attribute`, which
refuses a key the table does not define and a required key that is missing, so a reader can
rely on the table.
"""
from __future__ import annotations

import json
import os

from .errors import RunFileError
from .opening import as_str, open_h5
from .schema import TEST_ATTRIBUTES


def _spec(name):
    if name not in TEST_ATTRIBUTES:
        raise KeyError(f"unknown test-description attribute {name!r} (the schema defines "
                       f"{', '.join(sorted(TEST_ATTRIBUTES))})")
    return TEST_ATTRIBUTES[name]


def check_test_info(name, info):
    """Raise ValueError unless ``info`` has exactly keys the schema's attribute ``name``
    defines, every required one included."""
    spec = _spec(name)
    known = set(spec.key_names())
    unknown = sorted(set(info) - known)
    missing = [k.name for k in spec.keys if k.required and k.name not in info]
    if unknown or missing:
        raise ValueError(f"test description '{name}': "
                         + "; ".join(([f"keys not in the schema: {', '.join(unknown)} "
                                       "(add them to ballast/runfile/schema.py and "
                                       "docs/run-file.md)"] if unknown else [])
                                     + ([f"missing keys: {', '.join(missing)}"]
                                        if missing else [])))


def write_test_attribute(path, name, info):
    """Store ``info`` (a dict, JSON-serialisable) as the root attribute ``name`` of the closed
    run file ``path``, after `check_test_info`."""
    import h5py
    check_test_info(name, info)
    text = json.dumps(info)
    path = os.fspath(path)
    try:
        with h5py.File(path, "a") as f:
            f.attrs[name] = text
    except OSError as exc:
        raise RunFileError(f"cannot write attribute '{name}' to run file '{path}': {exc}") \
            from None


def read_test_attribute(path, name):
    """The test description ``name`` of a run file as a dict; `RunFileError` if it has none."""
    _spec(name)
    with open_h5(path) as f:
        if name not in f.attrs:
            raise RunFileError(f"run file '{os.fspath(path)}' has no '{name}' attribute (not "
                               "a run of that test, or the test did not finish)")
        return json.loads(as_str(f.attrs[name]))
