"""The registry that finds a brick's implementation from its config schema (the registries
themselves, one per brick, are in :mod:`gne.bricks`), and the import of every brick module."""
from __future__ import annotations

import importlib
import pkgutil
from typing import Any, Callable, Generic, Optional, TypeVar

from gne.errors import BrickError

T = TypeVar("T")


class Registry(Generic[T]):
    """Implementations of one brick, keyed by their config schema (a dataclass type)."""

    def __init__(self, brick: str):
        self.brick = brick
        self._impl: dict[type, type] = {}
        self.names: dict[type, str] = {}  # schema -> its option name in conf/<brick>/

    def register(self, schema: type, name: Optional[str] = None) -> Callable[[type[T]], type[T]]:
        """Class decorator: ``cls`` implements ``schema``; with ``name``, the schema is also
        stored in Hydra's ConfigStore as ``<brick>/base_<name>`` for the yaml's defaults."""

        def deco(cls: type[T]) -> type[T]:
            if schema in self._impl and self._impl[schema] is not cls:
                raise BrickError(f"{self.brick} schema {schema.__name__} registered twice")
            self._impl[schema] = cls
            if name is not None:
                self.names[schema] = name
                from hydra.core.config_store import ConfigStore

                ConfigStore.instance().store(group=self.brick, name=f"base_{name}", node=schema)
            return cls

        return deco

    def get(self, cfg: Any) -> type[T]:
        """The implementation of ``cfg``'s schema (a subclass of a registered schema inherits
        its brick); a BrickError naming the known schemas otherwise."""
        for klass in type(cfg).__mro__:  # a schema subclass inherits its parent's brick
            if klass in self._impl:
                return self._impl[klass]
        known = ", ".join(sorted(s.__name__ for s in self._impl))
        bases = ", ".join(f"base_{n}" for n in sorted(self.names.values()))
        kind = getattr(cfg, "kind", "?")  # any schema: a dataclass of the brick's group
        raise BrickError(f"no {self.brick} is registered for {type(cfg).__name__} (known: {known}): "
                         f"conf/{self.brick}/ yaml of {self.brick}.kind={kind} must start with a "
                         f"`defaults:` list naming its schema, one of {bases}")

    def make(self, cfg: Any, *args: Any, **kwargs: Any) -> T:
        """Build the implementation of ``cfg``'s schema: ``Impl(cfg, *args, **kwargs)``."""
        factory: Callable[..., T] = self.get(cfg)  # implementations take (cfg, ...)
        return factory(cfg, *args, **kwargs)

    def options(self) -> list[tuple[str, type]]:
        """(option name, implementation) of every schema registered with a name."""
        return [(self.names[s], c) for s, c in self._impl.items() if s in self.names]

    def schemas(self) -> list[type]:
        """Every registered schema."""
        return list(self._impl)

    def __iter__(self):
        return iter(self._impl.items())



BRICK_PACKAGES = ("gne.models", "gne.guides", "gne.explorers", "gne.planning", "gne.runners")
BRICK_MODULES = ("gne.actors",)
# modules of the brick packages that register nothing and import an optional extra: the brick
# that needs one imports it when it is built (JAX takes seconds to import, and may be absent)
LAZY_MODULES = frozenset({"gne.guides.sbx_jax"})
_loaded = False


def load_bricks() -> None:
    """Import every module of the brick packages (but :data:`LAZY_MODULES`), so that each
    registers itself."""
    global _loaded
    if _loaded:
        return
    for pkg_name in BRICK_PACKAGES:
        pkg = importlib.import_module(pkg_name)
        for info in pkgutil.iter_modules(pkg.__path__):
            if f"{pkg_name}.{info.name}" not in LAZY_MODULES:
                importlib.import_module(f"{pkg_name}.{info.name}")
    for name in BRICK_MODULES:
        importlib.import_module(name)
    _loaded = True
