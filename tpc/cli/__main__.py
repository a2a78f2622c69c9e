"""``python -m tpc.cli``: the ``tpc`` command line (:func:`tpc.cli.main`)."""

import sys

from tpc.cli import main

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
