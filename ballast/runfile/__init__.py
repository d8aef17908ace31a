"""The run file: schema ``ballastdem-run`` version 1, and the functions that read it.

A run file is HDF5 laid out as netCDF4 (dimension scales), written by `ballast.RunWriter` in
SWMR mode (single writer, multiple readers), so it can be read while it is being written and
after the writer was killed. The written specification is ``docs/run-file.md``; this package
owns its machine-readable form and is the one place that reads it below xarray:

- `schema`: variable tables, dimensions, root attributes, test descriptions, versions;
- `errors`: `RunFileError`;
- `opening`: `open_h5` (file type, truncation and schema checks; SWMR for a file open for
  writing), `complete_counts`;
- `checkpoint`: the two-slot checkpoint, written and read (`read_checkpoint`);
- `writer_state`: whether a file is being written, closed or left by a crash;
- `describe`: the summary ``ballast info`` prints;
- `testinfo`: the test-description attributes scenes write.

It needs numpy and h5py only (h5netcdf for `describe`'s listing and for creating files):
``import ballast.runfile`` loads neither the solver, nor the compiled core, nor xarray. The
xarray view of a run is `analysis.open_run`.

>>> from ballast import runfile
>>> print(runfile.describe("run.h5"))                      # doctest: +SKIP
>>> state = runfile.read_checkpoint("run.h5")              # doctest: +SKIP
>>> with runfile.open_h5("run.h5") as f:                   # doctest: +SKIP
...     n = runfile.complete_counts(f)["frame"]
"""
from .errors import RunFileError  # noqa: F401
from .schema import (CHECKPOINT_SCALARS, CHECKPOINT_SLOTS, CHECKPOINT_UNITS,  # noqa: F401
                     CHECKPOINT_VARIABLES, CONTACT_VARIABLES, CRUSHING_TEST, CYCLIC_TEST,
                     DIMENSIONS, EVENT_VARIABLES, GROUPS, HISTORY_VARIABLES, READ_KWARGS,
                     ROOT_ATTRIBUTES, ROOT_VARIABLES, SCHEMA, SCHEMA_VERSION, SCHEMA_VERSIONS,
                     TEMPLATE_VARIABLES, TEST_ATTRIBUTES, TRIAXIAL_TEST, UNLIMITED, WRITE_LIBVER,
                     Key,
                     TestAttribute, Variable, along, checkpoint_trailing_dims, create_variable,
                     key)
from .opening import (as_scalar, as_str, check_not_truncated, check_openable,  # noqa: F401
                      complete_count, complete_counts, damaged, h5_file, open_h5, read_array,
                      probe_metadata, read_counts, read_scene_text, shortest_lengths, superblock,
                      superblock_flags)
from .checkpoint import (CheckpointSlots, checkpoint_layout, define_checkpoint,  # noqa: F401
                         latest_slot, read_checkpoint)
from .writer_state import (clear_crashed, mark_closed, mark_writing,  # noqa: F401
                           write_state, written_here)
from .describe import describe  # noqa: F401
from .testinfo import check_test_info, read_test_attribute, write_test_attribute  # noqa: F401
