"""``python -m tpc``: the ``tpc`` command line (:mod:`tpc.cli`)."""

import sys

from tpc.cli import main

if __name__ == "__main__":
    sys.exit(main())
