"""``python -m tpc``: the ``tpc`` command line."""

import sys

from tpc.cli import main

sys.exit(main())
