"""ROS message <-> YAML/dict conversion with the rules of ``rosidl_runtime_py`` (Jazzy).

`message_to_ordereddict` / `message_to_yaml` produce what ``ros2 topic echo`` and
``ros2 action send_goal`` print:

* fields in ``.msg`` order, nested messages as nested mappings, block style;
* ``array.array`` / ``numpy.ndarray`` / lists become YAML sequences, numpy scalars Python
  scalars; ``bytes`` become a str of ``chr(byte)`` (as rosidl does, so ``byte[]`` fields read
  as text);
* `truncate_length` cuts strings/bytes to that many characters + ``'...'`` and sequences to
  that many items + a ``'...'`` item; `no_arr` replaces a sequence field by
  ``<sequence type: T, length: N>`` (``<array type: T[N]>``,
  ``<sequence type: T[MAX], length: N>`` for fixed/bounded ones); `no_str` replaces strings by
  ``<string length: <N>>``;
* PyYAML's own scalar formatting (``yaml.Dumper``): floats via ``repr`` (``0.1``,
  ``1.0e-05``, ``.inf``, ``.nan``), strings quoted only where YAML needs it, unicode as is,
  no line wrapping.

`set_message_fields` fills a message from a dict (e.g. ``yaml.safe_load`` of a goal given on
the command line) like rosidl's: unknown field -> AttributeError, wrong type -> TypeError or
ValueError, nested dicts and sequences of message dicts recurse, ``'auto'`` headers and
``'now'`` times optionally become stamp setters.
"""
from __future__ import annotations

import array
import copy
import sys
from collections import OrderedDict
from functools import partial
from typing import Any, Callable

import numpy
import yaml
from rosidl_parser.definition import (AbstractNestedType, AbstractString, AbstractWString,
                                      Array, BasicType, BoundedSequence, NamedType,
                                      NamespacedType, UnboundedSequence)

from ros2cli_lite.msg_types import import_namespaced_type

__all__ = ["message_to_ordereddict", "message_to_yaml", "set_message_fields",
           "set_message_fields_from_yaml", "to_yaml"]

_SEQUENCES = (list, tuple, array.array, numpy.ndarray)


class _OrderedDumper(yaml.Dumper):
    """``yaml.Dumper`` that writes OrderedDicts as plain mappings in insertion order.

    rosidl registers the same representer on ``yaml.Dumper`` itself; a subclass gives the
    same output without changing YAML dumping for the rest of the process.
    """


def _represent_ordereddict(dumper: yaml.Dumper, data: OrderedDict) -> yaml.nodes.MappingNode:
    pairs = [(dumper.represent_data(k), dumper.represent_data(v)) for k, v in data.items()]
    return yaml.nodes.MappingNode("tag:yaml.org,2002:map", pairs)


_OrderedDumper.add_representer(OrderedDict, _represent_ordereddict)


def _type_name(value_type: Any) -> str:
    if isinstance(value_type, BasicType):
        return value_type.typename
    if isinstance(value_type, AbstractString):
        return "string"
    if isinstance(value_type, AbstractWString):
        return "wstring"
    if isinstance(value_type, NamedType):
        return value_type.name
    if isinstance(value_type, NamespacedType):
        return "/".join(value_type.namespaced_name())
    return "unknown"


def _abbreviate_sequence(value: Any, field_type: Any) -> str:
    element = _type_name(field_type.value_type)
    if isinstance(field_type, Array):
        return f"<array type: {element}[{field_type.size}]>"
    if isinstance(field_type, BoundedSequence):
        return f"<sequence type: {element}[{field_type.maximum_size}], length: {len(value)}>"
    if isinstance(field_type, UnboundedSequence):
        return f"<sequence type: {element}, length: {len(value)}>"
    return "unknown"


def _convert(value: Any, field_type: Any = None, truncate_length: int | None = None,
             no_arr: bool = False, no_str: bool = False) -> Any:
    """One field value -> plain YAML-able data (the order of checks matters, as in rosidl)."""
    if isinstance(value, bytes):
        text = value if truncate_length is None else value[:truncate_length]
        suffix = "..." if truncate_length is not None and len(value) > truncate_length else ""
        return "".join(chr(c) for c in text) + suffix
    if isinstance(value, str):
        if no_str:
            return f"<string length: <{len(value)}>>"
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + "..."
        return value
    if isinstance(value, _SEQUENCES):
        # array.array and ndarray cannot hold mixed items (the '...'), so they become lists.
        container = tuple if isinstance(value, tuple) else list
        if no_arr and field_type is not None:
            return _abbreviate_sequence(value, field_type)
        items = list(value)
        truncated = truncate_length is not None and len(items) > truncate_length
        if truncated:
            items = items[:truncate_length]
        converted = [_convert(v, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)
                     for v in items]
        return container(converted + ["..."] if truncated else converted)
    if isinstance(value, dict):
        # Keys are never truncated: that could merge two keys into one.
        mapping = OrderedDict() if isinstance(value, OrderedDict) else {}
        for key, item in value.items():
            mapping[_convert(key)] = _convert(item, truncate_length=truncate_length,
                                              no_arr=no_arr, no_str=no_str)
        return mapping
    if isinstance(value, numpy.number):
        return value.item()
    if isinstance(value, (bool, float, int)):
        return value
    # Neither a collection nor a primitive: a nested message.
    return message_to_ordereddict(value, truncate_length=truncate_length, no_arr=no_arr,
                                  no_str=no_str)


def message_to_ordereddict(msg: Any, *, truncate_length: int | None = None,
                           no_arr: bool = False, no_str: bool = False) -> OrderedDict:
    """`msg` as an OrderedDict of its fields in definition order (values converted)."""
    result: OrderedDict = OrderedDict()
    for name, slot_type in zip(msg.get_fields_and_field_types().keys(), msg.SLOT_TYPES):
        result[name] = _convert(getattr(msg, name, None), slot_type, truncate_length,
                                no_arr, no_str)
    return result


def to_yaml(data: Any, *, flow_style: bool = False) -> str:
    """Dump converted data the way rosidl's `message_to_yaml` does."""
    return yaml.dump(data, Dumper=_OrderedDumper, allow_unicode=True, width=sys.maxsize,
                     default_flow_style=flow_style)


def message_to_yaml(msg: Any, *, truncate_length: int | None = None, no_arr: bool = False,
                    no_str: bool = False, flow_style: bool = False) -> str:
    """YAML text of `msg`, ending in a newline (``ros2 topic echo`` adds ``---``)."""
    return to_yaml(message_to_ordereddict(msg, truncate_length=truncate_length, no_arr=no_arr,
                                          no_str=no_str), flow_style=flow_style)


def _slot_types(msg: Any) -> dict[str, Any]:
    return dict(zip((slot[1:] for slot in msg.__slots__), msg.SLOT_TYPES))


def set_message_fields(msg: Any, values: Any, expand_header_auto: bool = False,
                       expand_time_now: bool = False) -> list[Callable[[Any], None]]:
    """Set `msg`'s fields from the mapping `values` (recursively).

    Returns setters for the ``'auto'`` header stamps / ``'now'`` times found when the expand
    options are on; call each with a ``builtin_interfaces/Time`` to fill it in.
    Raises AttributeError for a field `msg` does not have, TypeError/ValueError for a value
    that does not fit its field.
    """
    setters: list[Callable[[Any], None]] = []
    _set_fields(msg, values, setters, expand_header_auto, expand_time_now)
    return setters


def _set_fields(msg: Any, values: Any, setters: list[Callable[[Any], None]],
                expand_header_auto: bool, expand_time_now: bool) -> None:
    values = copy.deepcopy(values)  # never modify the caller's dict
    try:
        items = values.items()
    except AttributeError:
        raise TypeError(f"Value '{values}' is expected to be a dictionary but is a "
                        f"{type(values).__name__}") from None
    for name, given in items:
        current = getattr(msg, name)  # AttributeError names the unknown field
        field_class = type(current)
        qualified = f"{field_class.__module__}.{field_class.__name__}"
        if field_class is array.array:
            value: Any = array.array(current.typecode, given)
        elif field_class is numpy.ndarray:
            value = numpy.array(given, dtype=current.dtype)
        elif type(given) is field_class:
            value = given
        elif (qualified == "std_msgs.msg._header.Header" and given == "auto"
              and expand_header_auto):
            setters.append(partial(setattr, current, "stamp"))
            continue
        elif (qualified == "builtin_interfaces.msg._time.Time" and given == "now"
              and expand_time_now):
            setters.append(partial(setattr, msg, name))
            continue
        else:
            try:
                value = field_class(given)
            except TypeError:
                # A message class does not take a dict: fill a default instance instead.
                value = field_class()
                _set_fields(value, given, setters, expand_header_auto, expand_time_now)
        slot_type = _slot_types(msg)[name]
        if (isinstance(slot_type, AbstractNestedType)
                and isinstance(slot_type.value_type, NamespacedType)):
            element_class = import_namespaced_type(slot_type.value_type.namespaces,
                                                   slot_type.value_type.name)
            for index, element in enumerate(value):
                if not isinstance(element, element_class):
                    submessage = element_class()
                    _set_fields(submessage, element, setters, expand_header_auto,
                                expand_time_now)
                    value[index] = submessage
        setattr(msg, name, value)


def set_message_fields_from_yaml(msg: Any, text: str, **options: bool) -> list[Any]:
    """`set_message_fields` with values parsed from YAML text (``'{a: 1}'``, ``''`` = {})."""
    values = yaml.safe_load(text) if text.strip() else {}
    return set_message_fields(msg, values, **options)
