"""Registries of model parts by ``kind`` name: what run files name and rebuild.

A part family (map priors, linear components) keeps a ``{kind: class}`` dictionary;
:func:`register` adds a class to it under its ``kind`` attribute.  A kind belongs to one
class, except that a class redefined under the same module and name (a notebook cell run
again) replaces its earlier self.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any, TypeVar

import numpy as np

__all__ = ["checked_config", "qualified", "register"]

T = TypeVar("T", bound=type)


def qualified(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def register(registry: dict[str, T], cls: T, base: type, what: str) -> T:
    """Add ``cls`` (a subclass of ``base`` with a ``kind``) to ``registry``; return it."""
    if not (isinstance(cls, type) and issubclass(cls, base)) or not getattr(cls, "kind", ""):
        raise TypeError(f"expected a {base.__name__} subclass with a kind; got {cls!r}")
    kind = cls.kind  # type: ignore[attr-defined]
    taken = registry.get(kind, cls)
    if taken is not cls and qualified(taken) != qualified(cls):
        raise ValueError(f"expected a new {what} kind; {kind!r} is registered already by "
                         f"{qualified(taken)}")
    registry[kind] = cls
    return cls


def checked_config(part: Any, registry: Mapping[str, type], what: str) -> dict[str, Any]:
    """``part.config()``, refused unless it names the part's registered kind and rebuilds it.

    A run file stores the configuration and rebuilds the part as
    ``registry[kind](**keywords)``; a part that cannot be rebuilt is refused when a model is
    built, not after a long fit.
    """
    name, kind = type(part).__name__, str(part.kind)
    config = part.config()
    if not isinstance(config, Mapping) or config.get("kind") != part.kind:
        raise ValueError(f"expected {name}.config() to return {{'kind': {part.kind!r}, ...}} "
                         f"(the run file rebuilds the {what} from it); got {config!r}")
    owner = registry.get(part.kind)
    if owner is None:
        raise ValueError(f"expected {name} registered for run files (register_{what}); kind "
                         f"{part.kind!r} is not")
    if owner is not type(part):
        raise ValueError(f"expected {name} registered under a kind of its own (a run file would "
                         f"rebuild a {owner.__name__}, the class of kind {part.kind!r})")
    try:
        stored = json.loads(json.dumps(dict(config)))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"expected {name}.config() to be JSON-ready (the run file stores it); "
                         f"got {config!r}: {exc}") from None
    keywords = {k: v for k, v in stored.items() if k != "kind"}
    try:
        rebuilt: Any = registry[kind](**keywords)
    except TypeError as exc:
        raise ValueError(f"expected {name}(**config) to rebuild the {what} from {keywords!r} "
                         f"(the run file does so); it raised: {exc}") from None
    again = json.loads(json.dumps(dict(rebuilt.config())))
    differ = [k for k in sorted(set(vars(part)) | set(vars(rebuilt)))
              if not _same(vars(part).get(k), vars(rebuilt).get(k))]
    if again != stored or differ:
        where = f"attributes {differ} differ" if differ else f"it reports {again!r}"
        raise ValueError(f"expected {name}.config() to hold everything that sets the {what}: "
                         f"rebuilt from {stored!r}, {where}")
    return dict(config)


def _same(a: Any, b: Any) -> bool:
    """Whether two attribute values agree (arrays element by element)."""
    try:
        return bool(np.array_equal(a, b)) if isinstance(a, np.ndarray) or \
            isinstance(b, np.ndarray) else bool(a == b)
    except (TypeError, ValueError):  # values that cannot be compared are not judged
        return True
