"""A study's output directory: what it keeps for a resumed run, and the map.

::

    OUT/
      study.json              which study this is (its fingerprint, problem, settings)
      conditions/<key>.json   one per finished condition, written atomically as it arrives
      map.json, map.csv       the design map, assembled at the end of a run
      map.png                 the plot (written by the command, plots/study.py)

A directory is opened for a study only if it is new, empty, or holds ``study.json`` of the
same study (:meth:`~teleop_design.problem_file.study_file.StudySpec.fingerprint`): a run
never writes into a directory of another study or of the user's own files. Only the names
above are written; ``fresh`` deletes this study's kept conditions (``conditions/*.json``), and
nothing else.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import ProblemFileError

if TYPE_CHECKING:
    from ..problem_file.study_file import Condition, StudySpec

__all__ = ["IDENTITY", "MAP_FILES", "STUDY_SCHEMA", "StudyDirectory", "write_atomic"]

STUDY_SCHEMA = 1
"""Version of a condition's record and of the map (a kept record of another is recomputed)."""
IDENTITY = "study.json"
"""The file naming the study a directory holds."""
MAP_FILES = ("map.json", "map.csv")
"""The map's files, written at the end of each run."""
_KEPT = re.compile(r"^[0-9a-f]{16}\.json$")


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in its directory and a rename: a
    reader (or a run interrupted meanwhile) sees the old file or the new, never a part."""
    fd, tmp = tempfile.mkstemp(prefix=".teleop-design-", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


class StudyDirectory:
    """The output directory of one study (see the module docstring)."""

    def __init__(self, path: Path, spec: StudySpec) -> None:
        self.path, self.spec = path, spec
        self.fingerprint = spec.fingerprint()

    @classmethod
    def open(cls, path: Path, spec: StudySpec, *, fresh: bool = False) -> StudyDirectory:
        """The directory for ``spec``, created if needed.

        Raises
        ------
        ProblemFileError
            ``path`` is not a directory, cannot be written, or holds anything but this
            study's files (key ``out``).
        """
        path = Path(path)
        if os.path.lexists(path) and (path.is_symlink() or not path.is_dir()):
            raise ProblemFileError(str(path), "out", "exists and is not a directory")
        ident = path / IDENTITY
        if path.is_dir() and any(path.iterdir()):
            other = _read_identity(ident)
            if other is None:
                raise ProblemFileError(
                    str(path), "out", "is not empty and holds no study; not writing into it "
                    "(choose another output directory)")
            if other.get("fingerprint") != spec.fingerprint():
                raise ProblemFileError(
                    str(path), "out",
                    f"holds another study ({other.get('source', '?')}: another problem or "
                    f"other settings); not writing into it (choose another output directory)")
        try:
            (path / "conditions").mkdir(parents=True, exist_ok=True)
            self = cls(path, spec)
            if fresh:
                for f in (path / "conditions").iterdir():
                    if _KEPT.match(f.name) and f.is_file() and not f.is_symlink():
                        f.unlink()
            write_atomic(ident, json.dumps({
                "kind": "teleop-design study", "fingerprint": self.fingerprint,
                "source": spec.source, "title": spec.title, "problem": spec.problem.source,
                "problem_sha256": spec.problem_digest, "settings": spec.settings(),
            }, indent=1) + "\n")
        except OSError as exc:
            raise ProblemFileError(str(path), "out",
                                   f"cannot be written ({exc.strerror or exc})") from None
        return self

    def _file(self, condition_key: str) -> Path:
        return self.path / "conditions" / f"{condition_key}.json"

    def kept(self, condition: Condition) -> dict[str, Any] | None:
        """The record kept for ``condition`` by an earlier run of this study, else ``None``
        (also where the file is unreadable or of another study: it is computed again)."""
        f = self._file(condition.key)
        try:
            if f.is_symlink() or not f.is_file():
                return None
            rec = json.loads(f.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None

        if not isinstance(rec, dict) or rec.get("fingerprint") != self.fingerprint \
                or rec.get("study_schema") != STUDY_SCHEMA or rec.get("key") != condition.key \
                or rec.get("condition") != condition.as_dict():
            return None
        return rec

    def keep(self, record: Mapping[str, Any]) -> None:
        """Keep one condition's record (atomically)."""
        try:
            write_atomic(self._file(record["key"]), json.dumps(record, indent=1) + "\n")
        except OSError as exc:
            raise ProblemFileError(str(self.path), "out",
                                   f"cannot be written ({exc.strerror or exc})") from None

    def write_map(self, result: Any) -> list[Path]:
        """``map.json`` and ``map.csv`` of ``result`` (a
        :class:`~teleop_design.synthesis.study.StudyResult`); their paths."""
        import csv
        import io

        buf = io.StringIO()
        csv.writer(buf).writerows(result.table())
        paths = [self.path / n for n in MAP_FILES]
        try:
            write_atomic(paths[0], json.dumps(result.design_map(), indent=1) + "\n")
            write_atomic(paths[1], buf.getvalue())
        except OSError as exc:
            raise ProblemFileError(str(self.path), "out",
                                   f"cannot be written ({exc.strerror or exc})") from None
        return paths


def _read_identity(path: Path) -> dict[str, Any] | None:
    try:
        if path.is_symlink() or not path.is_file():
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("kind") == "teleop-design study" else None


