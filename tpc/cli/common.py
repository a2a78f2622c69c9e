"""What the commands that read a result folder share: its warnings printed (:func:`warn`) and the
files it reads (:func:`reading`, which an output file may not replace).
"""

from __future__ import annotations

import sys
from pathlib import Path

from tpc.core import exits


def warn(command: str, warnings) -> None:
    """The warnings of a read result (tpc.io.result_file.scenario_mismatch), one stderr line each."""
    for warning in warnings:
        print(f"tpc {command}: warning: {exits.safe_text(warning)}", file=sys.stderr)


def reading(result) -> tuple[Path, ...]:
    """The files a command reads of a result: its npz and the summary.json beside it."""
    from tpc.io.result_folder import SUMMARY_JSON

    return (result.npz, result.npz.parent / SUMMARY_JSON)
