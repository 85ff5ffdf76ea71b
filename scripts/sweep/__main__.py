"""``python -m sweep --spec FILE --out DIR [...]`` (run from scripts/, or with scripts/ on
PYTHONPATH): see ``sweep.cli``."""

import sys

from .cli import main

# The guard matters: the local cluster's worker processes are spawned and import the
# main module again.
if __name__ == "__main__":
    sys.exit(main())
