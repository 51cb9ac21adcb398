"""Import ROS 2 interface classes from their names, as ``rosidl_runtime_py.utilities`` does.

Accepted spellings: ``pkg/msg/Type``, ``pkg/Type`` (message), ``pkg/srv/Type``,
``pkg/action/Type``, and the derived types that appear as topic types in a graph or a
recording: ``pkg/action/Type_FeedbackMessage`` (``/x/_action/feedback``),
``pkg/action/Type_Goal``, ``pkg/srv/Type_Event`` (``/x/_service_event``), ``..._Request`` ...
The generated ``pkg.action`` module does not export every derived class (``_Goal``,
``_FeedbackMessage`` live only in its private submodule), so those are looked up next to
the owning interface class.
"""
from __future__ import annotations

import importlib
import re
from typing import Any, Sequence

__all__ = ["InterfaceTypeError", "get_action", "get_interface", "get_message", "get_service",
           "import_namespaced_type", "split_type_name"]

_KINDS = ("msg", "srv", "action")
_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


class InterfaceTypeError(ValueError):
    """A type name is malformed or names no importable interface."""


def split_type_name(name: str, default_kind: str) -> tuple[str, str, str]:
    """``'pkg/Type'`` or ``'pkg/kind/Type'`` -> (pkg, kind, Type). Raises InterfaceTypeError."""
    parts = name.split("/")
    if len(parts) == 2:
        package, kind, base = parts[0], default_kind, parts[1]
    elif len(parts) == 3:
        package, kind, base = parts
    else:
        raise InterfaceTypeError(f"invalid type name '{name}': expected 'pkg/{default_kind}/Type'"
                                 f" or 'pkg/Type'")
    if kind not in _KINDS or not _NAME_RE.match(package) or not _NAME_RE.match(base):
        raise InterfaceTypeError(f"invalid type name '{name}': expected 'pkg/{default_kind}/Type'"
                                 f" or 'pkg/Type'")
    return package, kind, base


def _import_kind_module(package: str, kind: str, name: str) -> Any:
    try:
        return importlib.import_module(f"{package}.{kind}")
    except ImportError as exc:
        raise InterfaceTypeError(
            f"no Python module '{package}.{kind}' ({exc}); is the interface package built "
            "and its install space sourced?") from exc


def _derived(module: Any, base: str) -> Any | None:
    """Find e.g. ``Fibonacci_FeedbackMessage`` next to the class ``Fibonacci``."""
    for index in range(len(base) - 1, 0, -1):  # longest owner first: ``A_B_Goal`` -> ``A_B``
        if base[index] != "_":
            continue
        owner = getattr(module, base[:index], None)
        if owner is None:
            continue
        owner_module = importlib.import_module(owner.__module__)
        found = getattr(owner_module, base, None)
        if found is not None:
            return found
    return None


def get_interface(name: str, kinds: Sequence[str] = _KINDS, default_kind: str = "msg") -> type:
    """The class for `name`; a two-part name is tried as each of `kinds` in order."""
    package, kind, base = split_type_name(name, default_kind)
    explicit = len(name.split("/")) == 3
    if explicit and kind not in kinds:
        raise InterfaceTypeError(f"'{name}' is not a type of kind {' or '.join(kinds)}")
    candidates = [kind] if explicit else list(kinds)
    errors: list[str] = []
    for candidate in candidates:
        try:
            module = _import_kind_module(package, candidate, name)
        except InterfaceTypeError as exc:
            errors.append(str(exc))
            continue
        found = getattr(module, base, None) or _derived(module, base)
        if isinstance(found, type):
            return found
        errors.append(f"'{package}.{candidate}' has no interface '{base}'")
    raise InterfaceTypeError(f"cannot import '{name}': " + "; ".join(errors))


def get_message(name: str) -> type:
    """Message class (also derived action/service parts when spelled with their kind)."""
    if len(name.split("/")) == 3:
        return get_interface(name)
    return get_interface(name, kinds=("msg",))


def get_service(name: str) -> type:
    """Service class from ``pkg/srv/Type`` or ``pkg/Type``."""
    return get_interface(name, kinds=("srv",), default_kind="srv")


def get_action(name: str) -> type:
    """Action class from ``pkg/action/Type`` or ``pkg/Type``."""
    return get_interface(name, kinds=("action",), default_kind="action")


def import_namespaced_type(namespaces: Sequence[str], name: str) -> type:
    """Class of a ``rosidl_parser.definition.NamespacedType`` (e.g. ['std_msgs', 'msg'])."""
    module = importlib.import_module(".".join(namespaces))
    found = getattr(module, name, None) or _derived(module, name)
    if found is None:
        raise InterfaceTypeError(f"cannot import '{'/'.join([*namespaces, name])}'")
    return found
