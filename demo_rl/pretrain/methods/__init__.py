"""The registry of pretraining methods: ``--method``'s choices, the ablation spec's method names, ``meta.json``.

A method is a :class:`~demo_rl.pretrain.base.PretrainMethod` in a module of its own; adding one is that module
plus one :func:`register` line below (see ``docs/pretraining.md``).
"""

from __future__ import annotations

from demo_rl.errors import ConfigError
from demo_rl.pretrain.base import PretrainMethod
from demo_rl.pretrain.methods.bc import BehaviourCloning
from demo_rl.pretrain.methods.dagger import DAgger
from demo_rl.pretrain.methods.gail import GAIL, BCThenGAIL
from demo_rl.pretrain.methods.hg_dagger import HGDAgger

_REGISTRY: dict[str, PretrainMethod] = {}


def register(method: PretrainMethod) -> PretrainMethod:
    """Add ``method`` under its ``name`` (a name already taken is a :class:`ConfigError`); returns it."""
    if method.name in _REGISTRY:
        raise ConfigError(f"a pretraining method named {method.name!r} is already registered")
    _REGISTRY[method.name] = method
    return method


def unregister(name: str) -> None:
    """Remove the method ``name`` (tests that register a toy method)."""
    _REGISTRY.pop(name, None)


def method_names() -> tuple[str, ...]:
    """The registered methods' names, in registration order."""
    return tuple(_REGISTRY)


def get_method(name: str) -> PretrainMethod:
    """The method registered as ``name``.

    Raises:
        ConfigError: no such method (the message lists the registered ones).
    """
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ConfigError(f"unknown pretraining method {name!r} (known: {', '.join(_REGISTRY)})") from None


def methods_with(option: str) -> tuple[str, ...]:
    """The names of the methods that take ``option`` (``expert``, ``init``, ``original_demos``)."""
    return tuple(n for n, m in _REGISTRY.items() if option in m.options)


register(BehaviourCloning())
register(GAIL())
register(BCThenGAIL())
register(DAgger())
register(HGDAgger())

__all__ = ["PretrainMethod", "get_method", "method_names", "methods_with", "register", "unregister"]
