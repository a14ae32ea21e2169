"""ROS 2 params files for the whole graph: check one before any node starts, and write the
commented default (``bringup/config/default.yaml``).

The nodes' own parameter tables (``SimConfig``, ``ExecutorConfig``, ``BrainParams``) are
the only definition of what is valid; this module reads a params file the way the nodes
will (node sections, ``/**`` for every node, ``ros__parameters``) and runs each node's
``from_values`` on what that node would receive, so a typo or a bad value is an error naming
``node.key`` instead of a node that exits after the graph started.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pathlib
import sys
import textwrap
from collections.abc import Mapping

import yaml

from petcat_brain.params import BrainParams
from petcat_runtime.params import ConfigError, ParameterTable, ParamSpec
from petcat_sim.runner import SimConfig
from petcat_skills.params import ExecutorConfig

#: Parameter tables by node name (the sections of a params file), in start order.
NODE_TABLES: dict[str, type[ParameterTable]] = {
    t.node_name: t for t in (SimConfig, ExecutorConfig, BrainParams)}
#: A params-file section that applies to every node.
ALL_NODES = "/**"
#: Parameters every rclpy node declares itself.
BUILTIN_PARAMETERS = {"use_sim_time": bool}
#: Parameters run_all.py has a flag for (it passes all but duration on each node's command
#: line, see run_all.node_specs, and stops the whole graph after --duration itself); the
#: default file leaves them commented out so that a copy of it does not fight the flags.
RUN_ALL_FLAGS: dict[tuple[str, str], str] = {
    ("petcat_sim", "clock_mode"): "--clock",
    ("petcat_sim", "seed"): "--seed",
    ("petcat_sim", "viewer"): "--viewer",
    ("petcat_sim", "duration"): "--duration",
    ("petcat_sim", "wait_for_subscribers"): "--record/--video (counts the listeners)",
    ("brain", "seed"): "--seed",
    ("brain", "personality"): "--personality",
    ("petcat_sim", "realtime_priority"): "--realtime-priority",
    ("skill_executor", "realtime_priority"): "--realtime-priority",
}
DEFAULT_PATH = pathlib.Path(__file__).resolve().parent / "config" / "default.yaml"
LINE = 100


def _sections(data: object) -> dict[str, dict[str, object]]:
    """{section: ros__parameters} of a parsed params file; ConfigError on a bad layout."""
    example = f"expected sections like '{SimConfig.node_name}: {{ros__parameters: {{...}}}}'"
    if not isinstance(data, Mapping) or not data:
        raise ConfigError(f"no node sections; {example}")
    out = {}
    valid = ", ".join([*NODE_TABLES, ALL_NODES])
    for key, body in data.items():
        name = key if key == ALL_NODES else str(key).removeprefix("/")
        if name not in NODE_TABLES and name != ALL_NODES:
            raise ConfigError(f"unknown node section {key!r}; the nodes are: {valid}", str(key))
        if not isinstance(body, Mapping) or set(body) != {"ros__parameters"}:
            raise ConfigError(f"section {key!r} must hold exactly one key, ros__parameters; "
                              f"{example}", str(key))
        params = body["ros__parameters"]
        if not isinstance(params, Mapping):
            raise ConfigError(f"{key}.ros__parameters must be a mapping of parameter names to "
                              "values", str(key))
        if name in out:
            raise ConfigError(f"node section {name!r} appears twice", name)
        out[name] = dict(params)
    return out


def _check_builtin(node: str, key: str, value: object) -> None:
    kind = BUILTIN_PARAMETERS[key]
    if not isinstance(value, kind):
        raise ConfigError(f"{node}.{key} = {value!r} must be true or false", f"{node}.{key}")


def validate(data: object) -> dict[str, dict[str, object]]:
    """The parameter values each node receives from a parsed params file, validated:
    {node: {name: value}} (only what the file sets). ConfigError naming ``node.key``."""
    sections = _sections(data)
    wildcard = sections.pop(ALL_NODES, {})
    for key, value in wildcard.items():
        if key in BUILTIN_PARAMETERS:
            _check_builtin(ALL_NODES, key, value)
        elif not any(key in t.names() for t in NODE_TABLES.values()):
            raise ConfigError(f"{ALL_NODES}.{key}: no node has a parameter {key!r}",
                              f"{ALL_NODES}.{key}")
    out = {}
    for node, table in NODE_TABLES.items():
        own = sections.get(node, {})
        for key, value in own.items():
            if key in BUILTIN_PARAMETERS:
                _check_builtin(node, key, value)
            elif key not in table.names():
                raise ConfigError(f"{node}.{key}: {node} has no parameter {key!r}; its "
                                  f"parameters are: {', '.join(table.names())}", f"{node}.{key}")
        # What rclpy hands the node: the /** entries it declares, then its own section.
        values = {k: v for k, v in wildcard.items() if k in table.names()}
        values.update({k: v for k, v in own.items() if k in table.names()})
        table.from_values(values, ros_types=True, scope=node)
        builtins = {k: v for k, v in {**wildcard, **own}.items() if k in BUILTIN_PARAMETERS}
        if values or builtins:
            out[node] = {**builtins, **values}
    return out


def load(path: str | pathlib.Path) -> dict[str, dict[str, object]]:
    """Read and validate a params file (see ``validate``); ConfigError on any problem."""
    try:
        text = pathlib.Path(path).read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read it: {exc.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"not valid YAML: {exc}") from None
    return validate(data)


# --------------------------------------------------------------------------- default file


def _scalar(value: object) -> str:
    return yaml.safe_dump(value, default_flow_style=True).removesuffix("\n...\n").strip()


def _comment(text: str, indent: str) -> list[str]:
    return textwrap.wrap(text, LINE - len(indent) - 2, initial_indent=f"{indent}# ",
                         subsequent_indent=f"{indent}# ", break_on_hyphens=False)


def _entry(node: str, spec: ParamSpec, indent: str) -> list[str]:
    lines = _comment(spec.doc, indent)
    runtime = "" if spec.read_only else (
        f"settable at runtime: ros2 param set /{node} {spec.name} VALUE")
    notes = [n for n in (spec.valid_values(), runtime) if n]
    if notes:
        lines += _comment("; ".join(notes), indent)
    setting = f"{spec.name}: {_scalar(spec.default)}"
    flag = RUN_ALL_FLAGS.get((node, spec.name))
    if flag is None:
        lines.append(f"{indent}{setting}")
    else:
        lines.append(f"{indent}# {setting}  # run_all.py: use {flag}")
    return lines


def render_default() -> str:
    """The text of bringup/config/default.yaml: every parameter of every node, at its
    default, described."""
    header = [
        "# petcat: every parameter of the sim, the skill executor and the brain, at its",
        "# default. GENERATED by scripts/write_default_config.py from the nodes' parameter",
        "# tables (petcat_sim.runner.SimConfig, petcat_skills.params.ExecutorConfig,",
        "# petcat_brain.params.BrainParams): change those, then rerun the script.",
        "#",
        "# Copy it, keep what you change, and pass it to every node:",
        "#   python bringup/run_all.py --config my.yaml   (checked before anything starts)",
        "#   python -m petcat_brain --ros-args --params-file my.yaml",
        "# Lines commented out with a flag name have a run_all.py flag (--clock, --seed,",
        "# --viewer, --duration): with run_all.py use the flag. A '/**' section applies to",
        "# every node.",
    ]
    lines = list(header)
    for node, table in NODE_TABLES.items():
        lines += ["", f"{node}:", "  ros__parameters:"]
        for i, spec in enumerate(table.specs()):
            if i:
                lines.append("")
            lines += _entry(node, spec, "    ")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- per-node scripts

#: How long to look for a /clock publisher: discovery takes 0.1-0.9 s on a quiet domain,
#: but over 2 s right after other graphs on the same domain stopped (measured in the test
#: suite: 2 of 3 runs of test_config + test_skills_node missed the sim's /clock with 2 s).
CLOCK_PROBE_S = 5.0


def clock_is_published(timeout: float = CLOCK_PROBE_S) -> bool:
    """True when some node publishes /clock (checked for up to ``timeout`` seconds)."""
    import time

    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("clock_probe", context=context)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if node.count_publishers("/clock") > 0:
                return True
            time.sleep(0.1)
        return False
    finally:
        rclpy.shutdown(context=context)


def resolve_use_sim_time(choice: str, tag: str) -> bool:
    """``true``/``false`` as given; ``auto``: sim time exactly when a /clock publisher exists."""
    if choice != "auto":
        return choice == "true"
    sim_time = clock_is_published()
    print(f"[{tag}] /clock {'found' if sim_time else 'not found'}: use_sim_time="
          f"{str(sim_time).lower()}", flush=True)
    return sim_time


def ros_param_arguments(params: dict[str, object], extra: list[str]) -> list[str]:
    """``--ros-args -p k:=v ...`` followed by the caller's own ROS arguments."""
    out = ["--ros-args"]
    for key, value in params.items():
        out += ["-p", f"{key}:={value}"]
    return out + [a for a in extra if a != "--ros-args"]


def node_script_parser(description: str) -> argparse.ArgumentParser:
    """The argument parser of a per-node script (run_brain.py, run_skills.py): its docstring
    as the description and the --use-sim-time flag they share; add the node's own flags."""
    p = argparse.ArgumentParser(description=description,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--use-sim-time", choices=("auto", "true", "false"), default="auto",
                   help="follow /clock; auto: yes when a /clock publisher is found within "
                        f"{CLOCK_PROBE_S:.0f} s")
    return p


def parse_node_script_args(parser: argparse.ArgumentParser, argv: list[str] | None = None
                           ) -> tuple[argparse.Namespace, list[str]]:
    """The script's arguments (default ``sys.argv[1:]``) up to a ``--``, and what follows it,
    which goes to the node's ``--ros-args`` unchanged."""
    argv = list(sys.argv[1:] if argv is None else argv)
    extra: list[str] = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1:]
    return parser.parse_args(argv), extra


def run_node_script(tag: str, node_module: str, use_sim_time: str,
                    params: dict[str, object], extra: list[str]) -> int:
    """Run ``node_module``'s ``main`` in this process as ``tag`` with ``params`` after a
    resolved use_sim_time (``resolve_use_sim_time``) and the ``extra`` ROS arguments.
    Discovery is local only unless ROS_AUTOMATIC_DISCOVERY_RANGE is set."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    sim_time = resolve_use_sim_time(use_sim_time, tag)
    node_main = importlib.import_module(node_module).main
    all_params = {"use_sim_time": "true" if sim_time else "false", **params}
    return node_main([tag, *ros_param_arguments(all_params, extra)])
