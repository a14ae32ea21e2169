"""The import rules of docs/architecture.md, checked on the source (no imports run).

Each module's imports are read with ``ast`` (function-level imports included, since they run
too) and followed through the project's own modules, so a rule also catches a forbidden
import two modules away."""

from __future__ import annotations

import ast
import functools
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("petcat_msgs_py", "petcat_runtime", "petcat_sim", "petcat_skills", "petcat_brain",
            "petcat_tools", "bringup")
#: Which project packages each package may import directly (besides itself).
MAY_IMPORT = {
    "petcat_msgs_py": set(),
    "petcat_runtime": {"petcat_msgs_py"},
    "petcat_sim": {"petcat_msgs_py", "petcat_runtime"},
    "petcat_skills": {"petcat_msgs_py", "petcat_runtime", "petcat_sim"},
    "petcat_brain": {"petcat_msgs_py", "petcat_runtime", "petcat_sim", "petcat_skills"},
    "bringup": {"petcat_msgs_py", "petcat_runtime", "petcat_sim", "petcat_skills",
                "petcat_brain"},
    "petcat_tools": {"petcat_msgs_py", "petcat_runtime", "petcat_sim", "petcat_skills",
                     "petcat_brain", "bringup"},
}
#: rclpy and the ROS 2 interface packages.
ROS = {"rclpy", "rcl_interfaces", "builtin_interfaces", "diagnostic_msgs", "geometry_msgs",
       "nav_msgs", "rosgraph_msgs", "sensor_msgs", "std_msgs", "std_srvs", "tf2_msgs",
       "visualization_msgs"}


def _module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for pkg in PACKAGES for p in (REPO / pkg).rglob("*.py")}
#: Names a script would import as (scripts/ on sys.path): never from a package.
SCRIPTS = {p.stem for p in (REPO / "scripts").glob("*.py")}


def is_ros_side(module: str) -> bool:
    """Modules that are ROS I/O by design: nodes, their entry points, the contract's ROS
    encoding, the node runner, the second driver; bringup and the graph tooling."""
    parts = module.split(".")
    return (parts[-1] in ("node", "__main__") or module.startswith("petcat_msgs_py.ros")
            or parts[-1].startswith("ros_") or module == "petcat_sim.kinematic_driver"
            or parts[0] in ("bringup", "petcat_tools"))


def _project_module(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


@functools.cache
def direct_imports(module: str) -> frozenset[str]:
    """Top-level names of everything ``module`` imports, and its project modules in full."""
    tree = ast.parse(MODULES[module].read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names
                         if f"{node.module}.{a.name}" in MODULES)
    return frozenset(names)


@functools.cache
def closure(module: str) -> tuple[frozenset[str], frozenset[str]]:
    """(project modules, outside top-level packages) that importing ``module`` runs."""
    seen: set[str] = set()
    outside: set[str] = set()
    stack = [module]
    while stack:
        m = stack.pop()
        if m in seen:
            continue
        seen.add(m)
        parts = m.split(".")
        stack.extend(".".join(parts[:i]) for i in range(1, len(parts))
                     if ".".join(parts[:i]) in MODULES)  # the packages' __init__ run too
        for name in direct_imports(m):
            top = name.split(".")[0]
            if top in PACKAGES:
                found = _project_module(name)
                if found:
                    stack.append(found)
            else:
                outside.add(top)
    return frozenset(seen), frozenset(outside)


def test_the_module_walk_sees_the_packages() -> None:
    assert len(MODULES) > 80
    nodes, outside = closure("petcat_skills.node")
    assert "petcat_skills.executor" in nodes and "rclpy" in outside


@pytest.mark.parametrize("package", sorted(MAY_IMPORT))
def test_packages_import_only_the_layers_below_them(package: str) -> None:
    bad = []
    for module in sorted(m for m in MODULES if m.split(".")[0] == package):
        for name in direct_imports(module):
            top = name.split(".")[0]
            if top in PACKAGES and top != package and top not in MAY_IMPORT[package]:
                bad.append(f"{module} imports {name}")
            if top in ("scripts", "tests") or top in SCRIPTS:
                bad.append(f"{module} imports {name} (a script)")
    assert not bad, "\n".join(bad)


def test_no_package_loads_a_script_by_path() -> None:
    bad = [m for m, path in MODULES.items()
           if "spec_from_file_location" in path.read_text() and "scripts" in path.read_text()]
    assert not bad, bad


def test_no_core_module_needs_rclpy_or_ros_messages() -> None:
    bad = []
    for module in sorted(m for m in MODULES if not is_ros_side(m)):
        ros = sorted(closure(module)[1] & ROS)
        if ros:
            bad.append(f"{module} pulls in {', '.join(ros)}")
    assert not bad, "\n".join(bad)


def test_the_skill_executor_runs_without_the_simulator() -> None:
    """What runs on a real Go1 (the executor node and everything it imports) must not need
    MuJoCo or the sim package."""
    modules, outside = closure("petcat_skills.node")
    assert not [m for m in modules if m.startswith("petcat_sim")]
    assert "mujoco" not in outside


def test_scripts_are_entry_points_into_the_packages() -> None:
    """No script imports another script (shared code lives in a package)."""
    scripts = {p.stem for p in (REPO / "scripts").glob("*.py")}
    bad = []
    for path in sorted((REPO / "scripts").glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module] if isinstance(node, ast.ImportFrom) and node.module else [])
            bad += [f"{path.name} imports {n}" for n in names if n.split(".")[0] in scripts]
    assert not bad, "\n".join(bad)
