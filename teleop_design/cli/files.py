"""The command's output files, written safely.

An existing file is overwritten only if teleop-design wrote it, as listed in the file
:data:`MANIFEST` of its directory, and never if it is the problem file read or a symbolic
link; every name is checked before anything is computed (``--plot``, ``--csv``, ``--out``,
``--report``).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import ProblemFileError
from .output import csv_table
from .problem import inputs

__all__ = ["MANIFEST", "PLOT_SUFFIXES", "check_file_path", "check_out_dir", "check_output",
           "check_plot_path", "read_manifest", "record_output", "refuse_foreign", "write_csv",
           "write_manifest", "write_outputs"]

from .names import MANIFEST, PLOT_SUFFIXES  # noqa: E402, F401  (defined where --help reads them)


def check_plot_path(text: str, args: argparse.Namespace | None = None, key: str = "--plot") -> Path:
    path = Path(text)
    if path.suffix.lower() not in PLOT_SUFFIXES:
        raise ProblemFileError(
            text, key,
            f"cannot write a {path.suffix or 'suffix-less'} file; use one of {', '.join(PLOT_SUFFIXES)}",
        )
    return check_file_path(text, key, args)



def same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def check_output(path: Path, key: str, inputs: Sequence[Path] = (), ours: set[str] | None = None) -> None:
    """Refuse to write ``path`` if that would overwrite an input or a file not teleop-design's.

    A file is teleop-design's when the :data:`MANIFEST` of its directory lists it (``ours``,
    read from there when ``None``); a symbolic link (dangling or not) never is.
    """
    for p in inputs:
        if same_file(path, p):
            raise ProblemFileError(
                str(path), key, "is the problem file this command reads; not overwriting it"
            )
    if not os.path.lexists(path):
        return
    if path.is_symlink():
        raise ProblemFileError(
            str(path), key, f"exists and is a symbolic link; not replacing it (choose another {key})"
        )
    if path.is_dir():
        raise ProblemFileError(str(path), key, "is a directory")
    if ours is None:
        ours = read_manifest(path.parent, key)
    if path.name not in ours:
        raise ProblemFileError(
            str(path), key,
            f"exists and was not written by teleop-design; not overwriting it (move it or "
            f"choose another {key})",
        )


def check_file_path(text: str, key: str, args: argparse.Namespace | None = None) -> Path:
    path = Path(text)
    if not path.parent.is_dir():
        raise ProblemFileError(text, key, f"directory {str(path.parent)!r} does not exist")
    if path.is_dir():
        raise ProblemFileError(text, key, "is a directory")
    check_output(path, key, inputs(args))
    return path


def save_figure(fig: Any, path: Path, key: str = "--plot", dpi: float | None = None) -> None:
    """Save a matplotlib figure to ``path`` (checked by :func:`check_plot_path`) and record it
    as ours; a failure to write names the file and ``key``."""
    try:
        fig.savefig(path, **({} if dpi is None else {"dpi": dpi}))
        record_output(path)
    except OSError as exc:
        raise ProblemFileError(str(path), key, f"cannot be written ({exc.strerror or exc})") from None


def record_output(path: Path) -> None:
    """List ``path`` in the :data:`MANIFEST` of its directory: teleop-design wrote it."""
    try:
        write_manifest(path.parent, read_manifest(path.parent) | {path.name})
    except (OSError, ProblemFileError):  # the output is written; only its record is lost
        pass



# --------------------------------------------------------------------------- outputs


def read_manifest(out_dir: Path, key: str = "--out") -> set[str]:
    path = out_dir / MANIFEST
    if not os.path.lexists(path):
        return set()
    try:
        if path.is_symlink() or not path.is_file():
            raise OSError(0, "not a regular file")
        with path.open("rb") as fh:
            data = fh.read(1 << 20)
        text = data.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else "not UTF-8 text"
        raise ProblemFileError(
            str(path), key, f"cannot be read ({why}); it lists the files teleop-design wrote here"
        ) from None
    return {line for line in text.splitlines() if line and not line.startswith("#")}


def write_manifest(out_dir: Path, names: set[str]) -> None:
    """Write the :data:`MANIFEST` atomically (a symbolic link there is replaced, not followed)."""
    fd, tmp = tempfile.mkstemp(prefix=".teleop-design-", dir=out_dir)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write("# files written here by teleop-design (overwritten on its next run here)\n")
            fh.write("".join(f"{name}\n" for name in sorted(names)))
        os.replace(tmp, out_dir / MANIFEST)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def check_out_dir(out_dir: Path, key: str = "--out") -> None:
    if os.path.lexists(out_dir) and not out_dir.is_dir():
        what = "a dangling symbolic link" if out_dir.is_symlink() else "not a directory"
        raise ProblemFileError(str(out_dir), key, f"exists and is {what}")


def write_outputs(
    out_dir: Path, writer: Callable[[Path], Sequence[Path]], *, key: str = "--out"
) -> list[Path]:
    """Run ``writer`` on a fresh directory and move what it wrote into ``out_dir``.

    ``out_dir`` is created if needed. Files there that teleop-design did not write (those
    not listed in its :data:`MANIFEST`) are never deleted or overwritten: if ``writer``
    produces a file of the same name the move is refused and nothing is changed. Files that
    an earlier run wrote are overwritten. Nothing else in ``out_dir`` is touched.

    Parameters
    ----------
    out_dir
        Where the outputs go.
    writer
        Writes its files into the directory it is given and returns their paths.
    key
        The option named in error messages (``"--out"``, ``"--report"``).

    Returns
    -------
    list of Path
        The files now in ``out_dir``, in the order ``writer`` returned them.

    Raises
    ------
    ProblemFileError
        ``out_dir`` is not a directory, cannot be created, or holds a file of the same name
        as an output that teleop-design did not write.
    """
    check_out_dir(out_dir, key)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=".teleop-design-", dir=out_dir))
    except OSError as exc:
        raise ProblemFileError(str(out_dir), key, f"cannot be written ({exc.strerror})") from None
    try:
        written = [Path(p).resolve().relative_to(stage.resolve()) for p in writer(stage)]
        ours = read_manifest(out_dir, key)
        for rel in written:
            listed = {(out_dir / rel).name} if rel.as_posix() in ours else set()
            check_output(out_dir / rel, key, ours=listed)
        for rel in written:
            (out_dir / rel).parent.mkdir(parents=True, exist_ok=True)
            os.replace(stage / rel, out_dir / rel)
        write_manifest(out_dir, ours | {rel.as_posix() for rel in written})
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return [out_dir / rel for rel in written]



def write_csv(report: Mapping[str, Any], path: Path) -> None:
    """Write :func:`csv_table` to ``path`` (recorded in the :data:`MANIFEST`)."""
    import csv

    try:
        with path.open("w", newline="", encoding="utf-8") as fh:
            csv.writer(fh).writerows(csv_table(report))
        record_output(path)
    except OSError as exc:
        raise ProblemFileError(str(path), "--csv", f"cannot be written ({exc.strerror or exc})") from None


def refuse_foreign(out_dir: Path, names: Sequence[str], key: str) -> None:
    """Fail early (before computing) if writing ``names`` into ``out_dir`` would overwrite a
    file teleop-design did not write, or replace a symbolic link."""
    check_out_dir(out_dir, key)
    if not out_dir.is_dir():
        return
    ours = read_manifest(out_dir, key)
    for n in names:
        check_output(out_dir / n, key, ours={Path(n).name} if n in ours else set())
