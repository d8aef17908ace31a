"""``python -m ballast.cli``: the ``ballast`` command."""
import sys

from . import main

sys.exit(main())
