"""The docs name only code that exists, and link only to what exists.

Every `.py` path and every `metriclearn.x.y` name a document mentions resolves, and every
relative link reaches a file and, after a `#`, one of its headings (GitHub's anchors).

The documents are the README, docs/*.md and the datasets' READMEs. A path is looked up from the
repository's root, from the document's folder and inside the package (`projection/sqp.py`); a
dotted name is imported as far as it is a module and then read attribute by attribute. A
short name in backticks whose first part is one of the package's modules (`robots.branch`,
`scene.ROBOT_SCENES`: every module name exists once) is resolved the same way, unless that
first part is also one of the Hydra config's keys or groups (`evaluation.folds`, `metric.options`),
it is a file name (`metrics.json`) or the docs use it for something else (`robot.points`, an instance).
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "metriclearn"
DOCUMENTS = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md"), *(ROOT / "datasets").rglob("README.md")])
PATH = re.compile(r"(?<![\w./-])((?:[\w-]+/)*[\w-]+\.py)\b")
DOTTED = re.compile(r"(?<![\w./-])(metriclearn(?:\.\w+)+)")
SHORT = re.compile(r"`(\w+(?:\.\w+)+)")
#: What `metriclearn.x` names that is not Python: the packaged Hydra configs and datasets.
RESOURCES = ("metriclearn.conf", "metriclearn.datasets")
#: The config's top-level keys and groups: `evaluation.folds` is a key, not the subpackage.
CONFIG_KEYS = {path.name for path in (ROOT / "conf").iterdir() if path.is_dir()} | {
    "optimizer",
    "hydra",
    "trainer",
    "metric",
    "dataset",
    "data",
    "model",
    "evaluation",
}
#: First parts that the docs use for other things: instances (`robot.points`, `learner.hparams`), JATOS's API.
OTHER_MEANINGS = {"robot", "learner", "jatos"}
LINK = re.compile(r"\]\(([^)\s]+)\)")
FILE_NAME = re.compile(r"\.(json|csv|png|pdf|yaml|css|js|txt|md|py|html|jzip|jas|ckpt|sqlite|zip)$")


def module_names() -> dict[str, str]:
    """Each module's and subpackage's last name -> its dotted name (names are unique: tests/test_layout.py)."""
    names = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        parts = parts[:-1] if parts[-1] == "__init__" else parts
        names[parts[-1]] = ".".join(parts)
    return names


def resolves(dotted: str) -> bool:
    """Import the longest module prefix of `dotted`, then read the rest as attributes."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            value = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for name in parts[cut:]:
            if not hasattr(value, name):
                return False
            value = getattr(value, name)
        return True
    return False


def path_exists(document: Path, path: str) -> bool:
    """From the root, the document's folder, the package; a bare file name also in scripts/ and tests/."""
    bases = (ROOT, document.parent, PACKAGE) + ((ROOT / "scripts", ROOT / "tests") if "/" not in path else ())
    return any((base / path).exists() for base in bases)


def references(document: Path) -> list[tuple[str, str]]:
    """(kind, text) of every path and name the document mentions, each once."""
    text = document.read_text(encoding="utf-8")
    found = {("path", match) for match in PATH.findall(text)}
    found |= {("name", match.rstrip(".")) for match in DOTTED.findall(text)}
    modules = module_names()
    for match in SHORT.findall(text):
        head = match.split(".")[0]
        if head in modules and head not in CONFIG_KEYS | OTHER_MEANINGS and not FILE_NAME.search(match):
            found.add(("name", modules[head] + match[len(head) :]))
    return sorted(found)


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda path: str(path.relative_to(ROOT)))
def test_every_path_and_name_a_document_mentions_exists(document):
    missing = [
        text
        for kind, text in references(document)
        if not text.startswith(RESOURCES) and not (path_exists(document, text) if kind == "path" else resolves(text))
    ]
    assert not missing, f"{document.relative_to(ROOT)} mentions what does not exist: {missing}"


def test_the_check_finds_a_missing_path_and_name(tmp_path):
    document = tmp_path / "doc.md"
    document.write_text(
        "`metriclearn/queries.py`, `metriclearn.robots.no_such_name`, `robots.branch.same_branch`, "
        "`scene.NO_SCENE`, `evaluation.folds=loqo`, `metrics.json`\n"
    )
    found = dict((text, kind) for kind, text in references(document))
    assert "metriclearn/queries.py" in found and not path_exists(document, "metriclearn/queries.py")
    assert not resolves("metriclearn.robots.no_such_name")
    assert resolves("metriclearn.robots.branch.same_branch")
    assert "metriclearn.geometry.scene.NO_SCENE" in found and not resolves("metriclearn.geometry.scene.NO_SCENE")
    assert not any("folds" in text or "json" in text for text in found)


def anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(document: Path) -> set[str]:
    return {
        anchor(line.lstrip("#")) for line in document.read_text(encoding="utf-8").splitlines() if line.startswith("#")
    }


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda path: str(path.relative_to(ROOT)))
def test_every_relative_link_reaches_a_file_and_heading(document):
    broken = []
    for target in LINK.findall(document.read_text(encoding="utf-8")):
        if re.match(r"[a-z]+:", target):
            continue
        path, _, fragment = target.partition("#")
        linked = (document.parent / path) if path else document
        if not linked.exists() or (fragment and fragment not in anchors(linked)):
            broken.append(target)
    assert not broken, f"{document.relative_to(ROOT)} links to what does not exist: {broken}"


def test_anchors_are_githubs():
    assert anchor(" Options (`metriclearn.projection.DEFAULTS`)") == "options-metriclearnprojectiondefaults"
    assert anchor(" Start dependence: one constant metric for every 7-DOF start?") == (
        "start-dependence-one-constant-metric-for-every-7-dof-start"
    )
    assert anchor(" 1. Pictures") == "1-pictures"
