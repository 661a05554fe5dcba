"""``teleop-design reproduce``: the paper's figures and a report comparing its numbers."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TextIO

from .files import check_out_dir, refuse_foreign, write_outputs

__all__ = ["run"]


def run(args: argparse.Namespace, out: TextIO) -> int:
    out_dir = Path(args.out)
    check_out_dir(out_dir)  # before the (slow) import of the report machinery
    from ..paper.report import reproduction_files, write_reproduction

    refuse_foreign(out_dir, reproduction_files(), "--out")  # before computing (~20 s)

    written = write_outputs(out_dir, write_reproduction)
    for p in written:
        out.write(f"{p}\n")
    out.write(f"{len(written)} files written to {args.out}\n")
    return 0



