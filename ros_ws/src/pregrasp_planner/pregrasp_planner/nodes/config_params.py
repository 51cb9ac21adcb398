"""A frozen config dataclass as ROS parameters, validated by the config itself.

Every field of a config (`ConfigGroup.config_type`) becomes one parameter
``<prefix>.<field>`` (a nested config dataclass: ``<prefix>.<field>.<subfield>``), declared with
the dataclass default, a description taken from the class docstring's ``Attributes:`` section
(so units and roles are written once) and, where the config validates a range, a
FloatingPointRange / IntegerRange. ROS ranges are closed: an open end, e.g. (0, 1e6], is
declared as [0, 1e6] and the config refuses 0 with its own message.

Values are read back through the config's own constructor, so its ``__post_init__`` refuses a
bad value with the same check and message as a library call: at start-up (``-p`` or
``--params-file``) as a ConfigError (exit code 2), on ``ros2 param set`` as a refused set whose
reason is the config's message. A set that passes replaces the config the *next* goal takes
(`NodeConfigs.snapshot`); a goal in progress keeps the one it took.
"""
from __future__ import annotations

import dataclasses
import inspect
import re
import threading
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

from pregrasp_runtime.node_runtime import ConfigError
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.node import Node
from rclpy.parameter import Parameter

from pregrasp_planner.errors import PlanningError

__all__ = ["ConfigGroup", "NodeConfigs", "ParamSpec", "build_config", "field_descriptions",
           "param_specs"]


@dataclass(frozen=True)
class ConfigGroup:
    """How one config dataclass is exposed as parameters.

    Attributes:
        prefix: parameter name prefix (the stage, e.g. "reach": ``reach.time_limit_s``).
        config_type: the frozen config dataclass; its defaults are the parameters' defaults.
        ranges: field -> (lo, hi) declared as the descriptor's range (closed; the config
            still checks open ends and limits that depend on other fields).
        exclude: fields the node sets itself per goal (not parameters; they keep their default).
        none_as: field -> the parameter value that stands for None (ROS has no None), for
            Optional fields; described in the parameter's description.
        nested: field -> the group of a nested config dataclass (its prefix is relative:
            "caging" under "rotation" gives ``rotation.caging.*``).
    """

    prefix: str
    config_type: type
    ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    exclude: frozenset[str] = frozenset()
    none_as: Mapping[str, Any] = field(default_factory=dict)
    nested: Mapping[str, "ConfigGroup"] = field(default_factory=dict)


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter: its name, ROS default value and descriptor."""

    name: str
    default: Any
    descriptor: ParameterDescriptor


_ENTRY = re.compile(r"^(\w+(?:\s*[,/]\s*\w+)*):\s+(.*)$")


def field_descriptions(config_type: type) -> dict[str, str]:
    """field -> its text in the class docstring's ``Attributes:`` section (Google style: an
    entry ``name: text`` or ``a, b: text`` / ``a / b: text`` at the section's indent, continued
    on deeper-indented lines; the section ends at a blank or unindented line). A shared entry's
    text starts with its field names."""
    lines = (inspect.getdoc(config_type) or "").splitlines()
    if "Attributes:" not in lines:
        return {}
    out: dict[str, list[str]] = {}
    current: list[str] | None = None
    for line in lines[lines.index("Attributes:") + 1:]:
        indent = len(line) - len(line.lstrip())
        if not line.strip() or indent == 0:
            break
        match = _ENTRY.match(line.strip()) if indent == 4 else None
        if match:
            names = re.split(r"\s*[,/]\s*", match.group(1))
            # An entry shared by several fields keeps its names: "a / b: ..." says which is which.
            current = [match.group(2) if len(names) == 1 else line.strip()]
            for name in names:
                out[name] = current
        elif current is not None:
            current.append(line.strip())
    return {name: " ".join(text) for name, text in out.items()}


def _ros_value(value: Any, where: str) -> Any:
    """A config field's value as a ROS parameter value (tuples as lists)."""
    if isinstance(value, tuple):
        if not value:  # ROS infers an array's type from its items
            raise TypeError(f"{where}: an empty tuple default has no ROS array type; give a "
                            "non-empty default or exclude the field")
        return list(value)
    if isinstance(value, (bool, int, float, str, list)):
        return value
    raise TypeError(f"{where}: {type(value).__name__} has no ROS parameter type (bool, int, "
                    "float, str or a tuple of one of them); exclude it or give it a nested "
                    "group")


def param_specs(group: ConfigGroup, _prefix: str | None = None) -> list[ParamSpec]:
    """Every parameter of `group`, in field order (nested groups' fields in place).

    Raises:
        ValueError: a field without a description in the docstring, or a range on a field
            that does not exist (so the mapping cannot silently lose a field).
    """
    prefix = group.prefix if _prefix is None else _prefix
    cls, docs = group.config_type, field_descriptions(group.config_type)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted((set(group.ranges) | group.exclude | set(group.none_as)
                      | set(group.nested)) - names)
    if unknown:
        raise ValueError(f"{cls.__name__} has no fields {unknown}; its fields are "
                         f"{sorted(names)}")
    defaults = cls()
    specs: list[ParamSpec] = []
    for f in dataclasses.fields(cls):
        if f.name in group.exclude:
            continue
        name = f"{prefix}.{f.name}"
        if f.name in group.nested:
            specs += param_specs(group.nested[f.name], name)
            continue
        if f.name not in docs:
            raise ValueError(f"{cls.__name__}.{f.name} is not described in the class "
                             "docstring's Attributes section (its parameter description)")
        default = getattr(defaults, f.name)
        description = docs[f.name]
        if f.name in group.none_as:
            if default is None:
                default = group.none_as[f.name]
            description += f" Parameter value {group.none_as[f.name]!r} = None."
        description += f" [{cls.__name__}.{f.name}]"
        value = _ros_value(default, name)
        descriptor = ParameterDescriptor(
            name=name, type=Parameter.Type.from_parameter_value(value).value,
            description=description,
            additional_constraints=f"checked by {cls.__name__}; a refused value names why")
        if f.name in group.ranges:
            lo, hi = group.ranges[f.name]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{name}: a range needs an int or float field, got {value!r}")
            if isinstance(value, int):
                descriptor.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi),
                                                         step=1)]
            else:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(lo), to_value=float(hi), step=0.0)]
        specs.append(ParamSpec(name, value, descriptor))
    return specs


def build_config(group: ConfigGroup, values: Mapping[str, Any],
                 _prefix: str | None = None) -> Any:
    """The group's config from parameter values (name -> ROS value; a missing name keeps the
    default), through the config's constructor.

    Raises:
        PlanningError: the config refused a value (its own message).
    """
    prefix = group.prefix if _prefix is None else _prefix
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(group.config_type):
        name = f"{prefix}.{f.name}"
        if f.name in group.exclude:
            continue
        if f.name in group.nested:
            kwargs[f.name] = build_config(group.nested[f.name], values, name)
        elif name in values:
            kwargs[f.name] = _config_value(group, f.name, values[name])
    return group.config_type(**kwargs)


def _config_value(group: ConfigGroup, field_name: str, value: Any) -> Any:
    """A ROS parameter value as the config field's (lists/arrays as tuples, none_as -> None)."""
    if field_name in group.none_as and value == group.none_as[field_name]:
        return None
    if isinstance(value, (list, tuple)) or type(value).__name__ == "array":
        return tuple(value)
    return value


class NodeConfigs:
    """A node's configs declared as parameters (`ConfigGroup` each), re-validated on every set.

    `snapshot()` is what a goal takes when it starts: prefix -> config. A parameter set builds
    every group's config from the new values; the set is refused with the config's message if
    any refuses, else the new configs replace the old ones for the next goal.
    """

    def __init__(self, node: Node, groups: Sequence[ConfigGroup]) -> None:
        self._groups = tuple(groups)
        self._lock = threading.Lock()
        values: dict[str, Any] = {}
        for spec in (s for g in self._groups for s in param_specs(g)):
            try:
                values[spec.name] = node.declare_parameter(spec.name, spec.default,
                                                           spec.descriptor).value
            except InvalidParameterTypeException as err:
                raise ConfigError(
                    f"parameter {spec.name} must be a {type(spec.default).__name__} like its "
                    f"default {spec.default!r} (write 60.0, not 60, for a float): {err}"
                ) from None
            except (InvalidParameterValueException, ParameterException) as err:
                raise ConfigError(f"parameter {spec.name}: {err}") from None
        try:
            self._configs = self._build(values)
        except PlanningError as err:
            raise ConfigError(f"parameters: {err}") from None
        self._values = values
        # Registered after the declarations: a declaration must not be judged with half of the
        # parameters still undeclared.
        node.add_on_set_parameters_callback(self._on_set)

    def snapshot(self) -> dict[str, Any]:
        """prefix -> the current config (a new dict; the configs are frozen)."""
        with self._lock:
            return dict(self._configs)

    def get(self, prefix: str) -> Any:
        """The current config of the group `prefix`."""
        with self._lock:
            return self._configs[prefix]

    def _build(self, values: Mapping[str, Any]) -> dict[str, Any]:
        return {g.prefix: build_config(g, values) for g in self._groups}

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        with self._lock:
            values = dict(self._values)
            values.update({p.name: p.value for p in parameters if p.name in values})
            try:
                configs = self._build(values)
            except PlanningError as err:
                return SetParametersResult(successful=False, reason=str(err))
            self._values, self._configs = values, configs
        return SetParametersResult(successful=True)
