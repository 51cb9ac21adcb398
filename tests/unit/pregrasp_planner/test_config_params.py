"""The stage configs as ROS parameters (nodes/config_params.py, nodes/node_params.py), no graph:
every field declared with a described, ranged descriptor; the declared ranges are the configs'
own; a value the config refuses is refused with the config's message; a set that passes is
what the next snapshot (goal) gets; config/params.yaml equals the dataclass defaults.

Node tests use one in-process rclpy context in a domain of their own; nothing spins (a
node's own set_parameters runs the same callbacks as the parameter services)."""
from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import random
from pathlib import Path
from typing import Any, Iterator

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from pregrasp_planner.errors import PlanningError  # noqa: E402
from pregrasp_planner.nodes.config_params import (ConfigGroup, NodeConfigs,  # noqa: E402
                                                  build_config, param_specs)
from pregrasp_planner.nodes.node_params import NODE_PARAMS, OrchestratorConfig  # noqa: E402
from pregrasp_planner.nodes.supervisor import NODES  # noqa: E402
from pregrasp_planner.task.rules import TARGET_REACH_TIME_LIMIT_S  # noqa: E402
from pregrasp_runtime.node_runtime import ConfigError  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parents[3]
PARAMS_YAML = REPO_ROOT / "ros_ws" / "src" / "pregrasp_planner" / "config" / "params.yaml"
GROUPS = [(node, g) for node, groups in NODE_PARAMS.items() for g in groups]
GROUP_IDS = [f"{node}:{g.prefix}" for node, g in GROUPS]

# Other fields a value near a range end needs to be valid (the configs' coupled limits).
COMPANIONS: dict[str, dict[str, Any]] = {
    "transport.edge_check_rad": {"transport.max_step_rad": 0.5},
    "transport.check_step_rad": {"transport.max_step_rad": 0.5},
    "transport.max_step_rad": {"transport.edge_check_rad": 1e-4,
                               "transport.check_step_rad": 1e-4},
    "rotation.theta_step_deg": {"rotation.theta_spread_deg": 0.0,
                                "rotation.min_theta_step_deg": 0.01},
    "rotation.theta_spread_deg": {"rotation.theta_step_deg": 45.0},
    "rotation.min_theta_step_deg": {"rotation.theta_step_deg": 45.0},
    "rotation.caging.sweep_limit_deg": {"rotation.caging.pivot_perturbations_deg": []},
}
# Values near the ends the config accepts where "end +- a little" is not one (roll steps must
# divide 360).
INSIDE_ENDS: dict[str, tuple[float, float]] = {"rotation.caging.roll_step_deg": (1.0, 180.0)}


def _expected_names(group: ConfigGroup, prefix: str) -> set[str]:
    names: set[str] = set()
    for f in dataclasses.fields(group.config_type):
        if f.name in group.exclude:
            continue
        if f.name in group.nested:
            names |= _expected_names(group.nested[f.name], f"{prefix}.{f.name}")
        else:
            names.add(f"{prefix}.{f.name}")
    return names


@pytest.mark.parametrize(("node", "group"), GROUPS, ids=GROUP_IDS)
def test_every_field_is_a_described_parameter(node: str, group: ConfigGroup) -> None:
    specs = param_specs(group)
    assert {s.name for s in specs} == _expected_names(group, group.prefix)
    assert len(specs) == len({s.name for s in specs})
    for s in specs:
        d = s.descriptor
        assert d.name == s.name
        field_name = s.name.rsplit(".", 1)[1]
        assert d.description.endswith(f".{field_name}]"), d.description
        assert len(d.description) > len(field_name) + 30, d.description  # real text
        assert d.type == Parameter.Type.from_parameter_value(s.default).value
    # The declared defaults build the dataclass defaults exactly.
    assert build_config(group, {s.name: s.default for s in specs}) == group.config_type()


@pytest.mark.parametrize(("node", "group"), GROUPS, ids=GROUP_IDS)
def test_declared_ranges_are_the_configs_own(node: str, group: ConfigGroup) -> None:
    """Just outside a declared range the config refuses; just inside both ends it accepts (so
    the range is neither wider nor narrower than the config's check). Every int/float field has
    a range."""
    defaults = {s.name: s.default for s in param_specs(group)}
    ranged = 0
    for s in param_specs(group):
        d = s.descriptor
        number = isinstance(s.default, (int, float)) and not isinstance(s.default, bool)
        assert number == bool(d.integer_range or d.floating_point_range), s.name
        if not number:
            continue
        ranged += 1
        is_int = isinstance(s.default, int)
        assert bool(d.integer_range) == is_int, s.name
        r = (d.integer_range or d.floating_point_range)[0]
        lo, hi = r.from_value, r.to_value

        def build(value: Any) -> Any:
            return build_config(group, {**defaults, **COMPANIONS.get(s.name, {}), s.name: value})

        outside = [lo - 1, hi + 1] if is_int else [lo - 1e-9 * max(1.0, abs(lo))]
        if not is_int and math.isfinite(hi):
            outside.append(hi + 1e-9 * max(1.0, abs(hi)))
        for value in outside:
            with pytest.raises(PlanningError, match=s.name.rsplit(".", 1)[1]):
                build(value)
        if s.name in INSIDE_ENDS:
            inside = INSIDE_ENDS[s.name]
        elif is_int:
            inside = (lo, hi)
        else:
            span = (hi - lo) if math.isfinite(hi) else 1e9
            inside = (lo + 1e-3 * span, hi - 1e-3 * span if math.isfinite(hi) else 1e9)
        for value in inside:
            build(value)  # accepted
    assert ranged > 0


def test_a_bad_default_for_a_group_is_found() -> None:
    """A range on a field the config does not have is an error, not silently dropped."""
    from pregrasp_planner.planners.reach.config import ReachConfig
    with pytest.raises(ValueError, match="no fields.*time_limit"):
        param_specs(ConfigGroup("reach", ReachConfig, ranges={"time_limit": (0.0, 1.0)}))


def _flatten(tree: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


def test_params_yaml_equals_the_dataclass_defaults() -> None:
    data = yaml.safe_load(PARAMS_YAML.read_text())
    assert set(data) == set(NODE_PARAMS)
    for node, groups in NODE_PARAMS.items():
        assert set(data[node]) == {"ros__parameters"}, node
        in_file = _flatten(data[node]["ros__parameters"])
        declared = {s.name: s.default for g in groups for s in param_specs(g)}
        assert in_file == declared, node
        for name, value in in_file.items():
            # rclpy refuses 60 for a double parameter: the file must say 60.0.
            assert type(value) is type(declared[name]), (node, name, value)


def test_params_yaml_is_installed() -> None:
    setup = (REPO_ROOT / "ros_ws" / "src" / "pregrasp_planner" / "setup.py").read_text()
    assert '("share/" + package_name + "/config", ["config/params.yaml"])' in setup


@pytest.mark.parametrize("package", ["pregrasp_planner", "wam_sim"])
def test_every_node_has_a_console_script(package: str) -> None:
    """`ros2 run PACKAGE NODE` runs `module:main` for every node of the graph (supervisor)."""
    tree = ast.parse((REPO_ROOT / "ros_ws" / "src" / package / "setup.py").read_text())
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call)
                and getattr(n.func, "id", "") == "setup")
    entry_points = ast.literal_eval(next(k.value for k in call.keywords
                                         if k.arg == "entry_points"))
    scripts = dict(line.replace(" ", "").split("=") for line in entry_points["console_scripts"])
    expected = {spec.module.rsplit(".", 1)[1]: f"{spec.module}:main" for spec in NODES
                if spec.module.startswith(package + ".")}
    assert expected and scripts == expected
    for target in expected.values():
        module, func = target.split(":")
        main = getattr(__import__(module, fromlist=[func]), func)
        # A console script calls main() with no arguments and exits with its return value.
        params = list(inspect.signature(main).parameters.values())
        assert len(params) == 1 and params[0].default is None, target


# --------------------------------------------------------------------- on a node
@pytest.fixture(scope="module")
def context() -> Iterator[Any]:
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=random.randint(141, 160))
    yield ctx
    rclpy.try_shutdown(context=ctx)


def _node(context: Any, name: str, overrides: list[Parameter] = ()) -> tuple[Node, NodeConfigs]:
    node = Node(name, context=context, parameter_overrides=list(overrides))
    try:
        return node, NodeConfigs(node, NODE_PARAMS[name])
    except BaseException:
        node.destroy_node()
        raise


def test_every_parameter_is_declared_with_its_descriptor(context: Any) -> None:
    for name, groups in NODE_PARAMS.items():
        node, _ = _node(context, name)
        try:
            for spec in (s for g in groups for s in param_specs(g)):
                assert node.get_parameter(spec.name).value == spec.default
                d = node.describe_parameter(spec.name)
                assert d.description == spec.descriptor.description
                assert list(d.floating_point_range) == list(spec.descriptor.floating_point_range)
                assert list(d.integer_range) == list(spec.descriptor.integer_range)
        finally:
            node.destroy_node()


def test_a_refused_set_names_the_configs_reason_and_changes_nothing(context: Any) -> None:
    node, configs = _node(context, "reach_planner")
    try:
        # In the declared range [0, 1e6], refused by ReachConfig's open end.
        result = node.set_parameters([Parameter("reach.time_limit_s", value=0.0)])[0]
        assert not result.successful
        assert result.reason == "reach: time_limit_s must be in (0, 1e6], got 0.0"
        assert node.get_parameter("reach.time_limit_s").value == 60.0
        assert configs.get("reach").time_limit_s == 60.0
        # Outside the declared range: refused by rclpy before the config is asked.
        result = node.set_parameters([Parameter("reach.max_goals", value=0)])[0]
        assert not result.successful and "out of range" in result.reason
        # The wrong type: refused (a float must be given as a float).
        result = node.set_parameters([Parameter("reach.time_limit_s", value=30)])[0]
        assert not result.successful and "Wrong parameter type" in result.reason
        result = node.set_parameters([Parameter("reach.hand_preshape", value="fist")])[0]
        assert not result.successful and "hand_preshape must be one of" in result.reason
    finally:
        node.destroy_node()


def test_a_valid_set_is_the_next_snapshot_not_the_current_one(context: Any) -> None:
    node, configs = _node(context, "rotation_planner")
    try:
        running = configs.snapshot()  # what a goal in progress holds
        result = node.set_parameters_atomically([
            Parameter("rotation.max_expansions", value=50),
            Parameter("rotation.caging.roll_step_deg", value=12.0),
            Parameter("rotation.caging.standoffs_m", value=[0.02, 0.03]),
            Parameter("approach.time_limit_s", value=5.0)])
        assert result.successful, result.reason
        nxt = configs.snapshot()
        assert (nxt["rotation"].max_expansions, nxt["rotation"].caging.roll_step_deg,
                nxt["rotation"].caging.standoffs_m) == (50, 12.0, (0.02, 0.03))
        assert nxt["approach"].time_limit_s == 5.0
        assert nxt["approach"].hand_preshape == "open"  # not a parameter: the rotation's choice
        assert running["rotation"].max_expansions == 200  # unchanged for the running goal
        assert running["approach"].time_limit_s == 60.0
        # Nested config's own check: 7 deg does not divide 360.
        result = node.set_parameters([Parameter("rotation.caging.roll_step_deg", value=7.0)])[0]
        assert not result.successful and "divide 360" in result.reason
    finally:
        node.destroy_node()


def test_coupled_fields_are_judged_together(context: Any) -> None:
    node, configs = _node(context, "transport_planner")
    try:
        result = node.set_parameters([Parameter("transport.edge_check_rad", value=0.3)])[0]
        assert not result.successful
        assert result.reason == ("transport: edge_check_rad must be in [0.0001, max_step_rad], "
                                 "got 0.3")
        result = node.set_parameters_atomically([Parameter("transport.max_step_rad", value=0.4),
                                                 Parameter("transport.edge_check_rad", value=0.3)])
        assert result.successful, result.reason
        assert configs.get("transport").edge_check_rad == 0.3
        # tolerance_rad: 0 stands for None (the object's own tolerance).
        assert configs.get("transport").tolerance_rad is None
        assert node.set_parameters([Parameter("transport.tolerance_rad", value=0.1)])[0].successful
        assert configs.get("transport").tolerance_rad == 0.1
        assert node.set_parameters([Parameter("transport.tolerance_rad", value=0.0)])[0].successful
        assert configs.get("transport").tolerance_rad is None
    finally:
        node.destroy_node()


def test_start_up_values_go_through_the_config(context: Any, tmp_path: Path) -> None:
    node, configs = _node(context, "transition_selector",
                          [Parameter("selection.theta_step_deg", value=30.0)])
    node.destroy_node()
    assert configs.get("selection").theta_step_deg == 30.0
    with pytest.raises(ConfigError, match=r"selection: percentile must be in \(0, 100\], got 0.0"):
        _node(context, "transition_selector", [Parameter("selection.percentile", value=0.0)])
    with pytest.raises(ConfigError, match=r"selection.percentile must be a float.*write 60.0"):
        _node(context, "transition_selector", [Parameter("selection.percentile", value=20)])
    with pytest.raises(ConfigError, match="planning_timeout_s is passed to every planning stage "
                                          r"as time_limit_s, and reach: time_limit_s must be"):
        _node(context, "orchestrator", [Parameter("fetch.planning_timeout_s", value=0.0)])


def test_orchestrator_config_checks() -> None:
    assert OrchestratorConfig() == OrchestratorConfig(60.0, 120.0, TARGET_REACH_TIME_LIMIT_S)
    with pytest.raises(PlanningError, match=r"fetch: execution_timeout_s must be in \(0, 1e6\]"):
        OrchestratorConfig(execution_timeout_s=math.inf)
