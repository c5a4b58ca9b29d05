"""Registries of model parts by ``kind`` name: what run files name and rebuild.

A part family (map priors, linear components) keeps a ``{kind: class}`` dictionary;
:func:`register` adds a class to it under its ``kind`` attribute.  A kind belongs to one
class, except that a class redefined under the same module and name (a notebook cell run
again) replaces its earlier self.
"""

from __future__ import annotations

from typing import TypeVar

__all__ = ["qualified", "register"]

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
