"""``petcat param list|get|set NODE [NAME [VALUE]]`` through the standard rcl_interfaces
parameter services every node offers (``/NODE/list_parameters``, ``get_parameters``,
``set_parameters``, ``describe_parameters``), like ``ros2 param``.

run_all.py starts the nodes ``petcat_sim``, ``skill_executor`` and ``brain``; their
parameters are declared from their tables (``petcat_runtime.ros_params``), most read-only
(set at start with ``--config`` or ``-p``); the brain's ``forced_mode`` and
``decision_period`` can be changed while it runs.
"""

from __future__ import annotations

from typing import Any

from bringup.cli.graph import START_HINT, CliError, Graph, domain

#: The nodes run_all.py starts (sim, skill executor, brain).
GRAPH_NODES = ("petcat_sim", "skill_executor", "brain")


def _node_name(node: str) -> str:
    return node if node.startswith("/") else "/" + node


def format_value(value: Any) -> str:
    """A parameter value as the YAML you would give ``param set``."""
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
        items = list(value.tolist() if hasattr(value, "tolist") else value)
        return "[" + ", ".join(format_value(v) for v in items) + "]"
    return str(value)


class ParameterClient:
    """The parameter services of one node, waited for and called in bounded steps."""

    def __init__(self, graph: Graph, node: str, timeout: float) -> None:
        from rcl_interfaces.srv import (
            DescribeParameters,
            GetParameters,
            ListParameters,
            SetParameters,
        )

        self.graph = graph
        self.node = _node_name(node)
        self.timeout = timeout
        make = graph.node.create_client
        self.list_client = make(ListParameters, f"{self.node}/list_parameters")
        self.get_client = make(GetParameters, f"{self.node}/get_parameters")
        self.set_client = make(SetParameters, f"{self.node}/set_parameters")
        self.describe_client = make(DescribeParameters, f"{self.node}/describe_parameters")
        if not graph.spin_until(self.list_client.service_is_ready, timeout):
            nodes = graph.node_names()
            if nodes:
                raise CliError(f"no node {self.node} answering on ROS_DOMAIN_ID={domain()} "
                               f"within {timeout:g} s; nodes there: {', '.join(nodes)}")
            raise CliError(f"no node {self.node} on ROS_DOMAIN_ID={domain()} within "
                           f"{timeout:g} s and no other node either: {START_HINT}. "
                           f"run_all.py starts {', '.join(GRAPH_NODES)}")

    def _call(self, client: Any, request: Any) -> Any:
        if not self.graph.spin_until(client.service_is_ready, self.timeout):
            raise CliError(f"{client.srv_name} is not available")
        future = client.call_async(request)
        if not self.graph.spin_until(future.done, self.timeout):
            raise CliError(f"{client.srv_name} did not answer within {self.timeout:g} s")
        return future.result()

    def names(self) -> list[str]:
        from rcl_interfaces.srv import ListParameters

        return sorted(self._call(self.list_client, ListParameters.Request()).result.names)

    def get(self, names: list[str]) -> list[Any]:
        """ParameterValue messages, in the order of ``names``."""
        from rcl_interfaces.srv import GetParameters

        return list(self._call(self.get_client, GetParameters.Request(names=names)).values)

    def describe(self, names: list[str]) -> list[Any]:
        from rcl_interfaces.srv import DescribeParameters

        request = DescribeParameters.Request(names=names)
        return list(self._call(self.describe_client, request).descriptors)

    def set(self, name: str, value: Any) -> Any:
        from rcl_interfaces.msg import Parameter
        from rcl_interfaces.srv import SetParameters

        request = SetParameters.Request(parameters=[Parameter(name=name, value=value)])
        return self._call(self.set_client, request).results[0]

    def require(self, name: str) -> Any:
        """The current ParameterValue of ``name``; an unknown name is a CliError."""
        from rcl_interfaces.msg import ParameterType

        value = self.get([name])[0] if name in self.names() else None
        if value is None or value.type == ParameterType.PARAMETER_NOT_SET:
            raise CliError(f"{self.node} has no parameter {name!r}; its parameters: "
                           f"{', '.join(self.names())}")
        return value


def param_command(action: str, node: str, name: str | None, value: str | None,
                  timeout: float) -> int:
    from rcl_interfaces.msg import ParameterType
    from rclpy.parameter import get_parameter_value, parameter_value_to_python

    with Graph("param") as graph:
        client = ParameterClient(graph, node, timeout)
        if action == "list":
            names = client.names()
            values = client.get(names)
            descriptors = client.describe(names)
            width = max((len(n) for n in names), default=0)
            for n, v, d in zip(names, values, descriptors, strict=True):
                flag = "  (read-only)" if d.read_only else ""
                print(f"{n.ljust(width)}  {format_value(parameter_value_to_python(v))}{flag}")
            return 0
        assert name is not None
        current = client.require(name)
        if action == "get":
            print(f"{name}: {format_value(parameter_value_to_python(current))}")
            return 0
        assert value is not None
        new = get_parameter_value(value)
        if (current.type == ParameterType.PARAMETER_DOUBLE
                and new.type == ParameterType.PARAMETER_INTEGER):
            new = get_parameter_value(repr(float(new.integer_value)))  # 3 -> 3.0
        result = client.set(name, new)
        if not result.successful:
            hint = (" (read-only parameters are set when the node starts: petcat run "
                    "--config FILE, see bringup/config/default.yaml)"
                    if "read-only" in result.reason else "")
            raise CliError(f"{client.node} refused {name} = {value}: "
                           f"{result.reason or 'no reason given'}{hint}")
        print(f"set {client.node} {name}: {format_value(parameter_value_to_python(new))}")
    return 0
