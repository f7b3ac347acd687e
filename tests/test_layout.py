"""The package's layout rules (the README's package map): a root of `__init__` and `errors`, unique module names, imports one way.

Each module's imports are read from its source (`ast`), including those inside functions: an
import in a function body is still a dependency, only a later one.
"""

from __future__ import annotations

import ast
from collections import Counter
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "metriclearn"
#: The study's order: a part may import itself and the parts before it, never one after it.
ORDER = (
    "errors",
    "geometry",
    "robots",
    "model",
    "constraints",
    "projection",
    "data",
    "questions",
    "learning",
    "simulation",
    "design",
    "evaluation",
    "analysis",
    "plots",
    "reports",
    "survey",
    "cli",
)
#: The frameworks stay at the edges: the parts that may import them.
FRAMEWORKS = ("lightning", "hydra", "omegaconf", "matplotlib")
EDGES = ("learning.lightning", "plots", "survey", "cli")


def modules() -> list[Path]:
    return sorted(path for path in PACKAGE.rglob("*.py"))


def part_of(dotted: str) -> str:
    """'metriclearn.learning.lightning.learner' -> 'learning.lightning'; 'metriclearn.robots.robot' -> 'robots'."""
    names = dotted.split(".")[1:]
    if names[:2] == ["learning", "lightning"]:
        return "learning.lightning"
    return names[0] if names else ""


def imported(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            if node.module == "metriclearn":  # from metriclearn import robots: the part is the name
                found |= {f"metriclearn.{alias.name}" for alias in node.names}
    return found


def dotted_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def test_the_root_holds_only_init_and_errors():
    assert sorted(path.name for path in PACKAGE.glob("*.py")) == ["__init__.py", "errors.py"]
    assert {part_of(dotted_name(path)) for path in modules()} - {""} <= set(ORDER) | {"learning.lightning"}


def test_every_module_name_exists_once():
    names = Counter(path.stem for path in modules() if path.stem not in ("__init__", "__main__"))
    assert [name for name, count in names.items() if count > 1] == []


@pytest.mark.parametrize("path", modules(), ids=lambda path: dotted_name(path))
def test_imports_run_one_way_along_the_study(path):
    own = part_of(dotted_name(path))
    if own == "":
        return  # the root's __init__ re-exports the public API
    rank = ORDER.index("learning" if own == "learning.lightning" else own)
    later = []
    for name in imported(path):
        if not name.startswith("metriclearn.") or name in ("metriclearn.conf", "metriclearn.datasets"):
            continue
        other = part_of(name)
        other_rank = ORDER.index("learning" if other == "learning.lightning" else other)
        # learning.lightning is learning's edge: learning itself never imports it
        if other_rank > rank or (other == "learning.lightning" and own == "learning"):
            later.append(name)
    assert later == [], f"{dotted_name(path)} ({own}) imports parts that come after it: {sorted(later)}"


@pytest.mark.parametrize("framework", FRAMEWORKS)
def test_frameworks_are_imported_only_at_the_edges(framework):
    outside = [
        dotted_name(path)
        for path in modules()
        if any(name.split(".")[0] == framework for name in imported(path)) and part_of(dotted_name(path)) not in EDGES
    ]
    assert outside == []
