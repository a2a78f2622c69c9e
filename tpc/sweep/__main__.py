"""``python -m tpc.sweep SWEEP.toml --out DIR ...``: :func:`tpc.sweep.cli.main`."""

import sys

from tpc.sweep.cli import main

sys.exit(main())
