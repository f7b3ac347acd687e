"""Package attributes imported on first use (PEP 562), so that the frameworks stay at the edges.

`metriclearn` and `metriclearn.data` list their Lightning and matplotlib parts in `__all__`
but import them only when they are first looked up: ``import metriclearn`` and the robots,
projection, data, queries and simulation modules then load without Lightning, Hydra or
metriclearn's figures.

>>> namespace = {"__name__": "demo"}
>>> getattr_, dir_ = lazy_exports(namespace, {"pi": "math:pi", "json": "json"})
>>> getattr_("pi"), getattr_("json").__name__, sorted(namespace)
(3.141592653589793, 'json', ['__name__', 'json', 'pi'])
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, MutableMapping
from importlib import import_module
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(
    namespace: MutableMapping[str, Any], targets: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` for a module's lazily imported names.

    `namespace` is the module's ``globals()``; `targets` maps each name to ``"module:attribute"``,
    or to ``"module"`` when the name is that module itself. The first lookup imports the target
    and stores it in the namespace, so later lookups find it there directly.
    """

    def __getattr__(name: str) -> Any:
        if name not in targets:
            raise AttributeError(f"module {namespace['__name__']!r} has no attribute {name!r}")
        module, _, attribute = targets[name].partition(":")
        value = import_module(module)
        namespace[name] = getattr(value, attribute) if attribute else value
        return namespace[name]

    def __dir__() -> list[str]:
        return sorted({*namespace, *targets})

    return __getattr__, __dir__
