"""`RunFileError`: the one error class of run files, for the writer and every reader."""
from ..errors import BallastError     # ballast/errors.py imports nothing: stays light


class RunFileError(BallastError, OSError):
    """A run file that cannot be created, opened or read as schema ``ballastdem-run``:
    missing, truncated, not HDF5, foreign, of an unknown schema version, or damaged."""
