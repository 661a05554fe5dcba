"""The documentation ships with the package and what points to it exists."""

from __future__ import annotations

import importlib.resources
import re
from pathlib import Path

import teleop_design

PACKAGE = Path(teleop_design.__file__).resolve().parent
DOCS = PACKAGE / "docs"


def test_model_page_is_package_data() -> None:
    page = importlib.resources.files("teleop_design").joinpath("docs/model.md")
    text = page.read_text(encoding="utf-8")
    for section in ("## 1. One effector", "Controller (each effector)", "## 2. The teleoperator",
                    "## 3. Performance criteria", "## 4. The design problem"):
        assert section in text


def test_every_page_is_in_the_index() -> None:
    index = (DOCS / "README.md").read_text(encoding="utf-8")
    for page in DOCS.glob("*.md"):
        if page.name != "README.md":
            assert f"]({page.name})" in index, page.name


def test_docstrings_point_to_pages_that_exist() -> None:
    missing = []
    for src in PACKAGE.rglob("*.py"):
        for name in re.findall(r"docs/([\w.-]+\.md)", src.read_text(encoding="utf-8")):
            if not (DOCS / name).is_file():
                missing.append(f"{src.relative_to(PACKAGE)}: docs/{name}")
    assert not missing
