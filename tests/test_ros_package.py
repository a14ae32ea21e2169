"""The ROS 2 package (package.xml, setup.py, launch/petcat.launch.py): its structure here,
and, where a system ROS 2 Jazzy is installed, a real ``colcon build`` and ``ros2 launch``.

The launch file runs here under small stand-ins for ``launch``/``launch_ros`` (no wheels
of them exist for pip), which record what it asks for; what it starts is compared with
what run_all.py's own ``node_specs`` starts for the same choices."""

from __future__ import annotations

import ast
import importlib
import importlib.util
import os
import pathlib
import shutil
import subprocess
import sys
import types
import xml.etree.ElementTree as ET
import zipfile

import pytest

from bringup import launch_graph, run_all

REPO = pathlib.Path(__file__).resolve().parents[1]
LAUNCH_FILE = REPO / "launch" / "petcat.launch.py"
JAZZY = pathlib.Path("/opt/ros/jazzy")
#: What issue 17 asks package.xml for, besides what the code imports.
REQUIRED_DEPENDS = {"rclpy", "sensor_msgs", "nav_msgs", "geometry_msgs", "std_msgs",
                    "visualization_msgs", "diagnostic_msgs", "rosgraph_msgs", "launch",
                    "launch_ros"}
CODE_DIRS = ("petcat_msgs_py", "petcat_runtime", "petcat_sim", "petcat_skills", "petcat_brain",
             "bringup", "petcat_tools", "launch")


def _is_ros_package(name: str) -> bool:
    return (name in ("rclpy", "launch", "launch_ros") or name.endswith(("_msgs", "_srvs"))
            or name.endswith("_interfaces"))


def ros_packages_imported() -> set[str]:
    """Top-level ROS packages any module of the project imports (function-level too)."""
    found = set()
    for d in CODE_DIRS:
        for path in (REPO / d).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                found.update(n.split(".")[0] for n in names if _is_ros_package(n.split(".")[0]))
    return found


# --------------------------------------------------------------------------- package.xml


def test_package_xml_is_format_3_ament_python_with_every_imported_ros_package():
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == "petcat"
    assert root.findtext("license") == "MIT"
    assert root.findtext("version") and root.find("maintainer").get("email")
    assert root.find("export").findtext("build_type") == "ament_python"
    # format 3 allows these dependency tags; a misspelt tag would silently mean nothing
    allowed = {"name", "version", "description", "maintainer", "license", "url", "author",
               "depend", "build_depend", "exec_depend", "test_depend", "buildtool_depend",
               "build_export_depend", "doc_depend", "export", "member_of_group", "conflict",
               "replace"}
    assert {child.tag for child in root} <= allowed
    depends = {e.text for e in root.iter("exec_depend")} | {e.text for e in root.iter("depend")}
    imported = ros_packages_imported()
    assert {"rclpy", "sensor_msgs", "launch_ros"} <= imported  # the walk sees the code
    assert not imported - depends, f"imported but not in package.xml: {imported - depends}"
    assert not REQUIRED_DEPENDS - depends


def test_setup_py_installs_the_ros_files_and_the_executables_exist():
    assert (REPO / "resource" / "petcat").is_file()
    tree = ast.parse((REPO / "setup.py").read_text())
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call)
                and getattr(n.func, "id", "") == "setup")
    assert {k.arg for k in call.keywords if k.arg} <= {"data_files", "options"}  # + pyproject
    tomllib = pytest.importorskip("tomllib")
    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    wanted = {*launch_graph.EXECUTABLES.values(), launch_graph.WAIT_BRAIN_READY,
              launch_graph.STOP_AFTER, launch_graph.LAUNCH_PLAN}
    assert wanted <= set(scripts)
    for name in wanted:
        module, _, function = scripts[name].partition(":")
        assert callable(getattr(importlib.import_module(module), function)), name


#: How colcon reads a package's setup() arguments (colcon-python-setup-py 0.2.9, shortened):
#: run_setup up to the config, then repr(), which colcon parses with ast.literal_eval.
COLCON_INTROSPECTION = """
import sys
from distutils.core import run_setup
dist = run_setup('setup.py', script_args=('--dry-run',), stop_after='config')
data = {k: v for k, v in dist.__dict__.items() if not k.startswith('_') and not callable(v)
        and k not in ('cmdclass', 'distclass', 'ext_modules', 'metadata')
        and k not in dist.display_option_names}
data['metadata'] = {k: v for k, v in dist.metadata.__dict__.items()
                    if k not in ('license_files', 'provides_extras')}
sys.stdout.write(repr(data))
"""


def _colcon_view(cwd: pathlib.Path) -> dict:
    proc = subprocess.run([sys.executable, "-c", COLCON_INTROSPECTION], cwd=cwd,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return ast.literal_eval(proc.stdout)


def test_colcon_can_read_setup_py_in_the_checkout_and_in_its_build_directory(tmp_path):
    """colcon reads the setup() arguments in the checkout, then (--symlink-install) runs
    ``setup.py develop`` in build/petcat, where it links setup.py, the packages and the data
    files but not pyproject.toml. Both must give the package, its packages, data files and
    console scripts."""
    in_checkout = _colcon_view(REPO)
    build = tmp_path / "build"
    build.mkdir()
    for item in ["setup.py", *{p.split(".")[0] for p in in_checkout["packages"]}]:
        (build / item).symlink_to(REPO / item)
    in_build = _colcon_view(build)
    for view in (in_checkout, in_build):
        assert view["metadata"]["name"] == "petcat"
        assert ("share/petcat", ["package.xml"]) in view["data_files"]
        scripts = view["entry_points"]["console_scripts"]
        assert {s.split(" = ")[0] for s in scripts} >= set(launch_graph.EXECUTABLES.values())
        assert view["command_options"]["install"]["install_scripts"][1] == "$base/lib/petcat"
    assert sorted(in_build["packages"]) == sorted(in_checkout["packages"])


@pytest.mark.timeout(400)
def test_a_wheel_installs_the_ros_files_into_share_petcat(tmp_path: pathlib.Path):
    """What colcon's ``setup.py install`` puts under the prefix, a wheel carries as data:
    the ament index marker, package.xml, the launch file and the default params."""
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
         "--quiet", "-w", str(tmp_path), str(REPO)],
        capture_output=True, text=True, timeout=360)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    (wheel,) = tmp_path.glob("petcat-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    data = {n.split(".data/data/", 1)[1] for n in names if ".data/data/" in n}
    assert data >= {"share/ament_index/resource_index/packages/petcat",
                    "share/petcat/package.xml", "share/petcat/launch/petcat.launch.py",
                    "share/petcat/config/default.yaml"}
    entry_points = next(n for n in names if n.endswith("entry_points.txt"))
    text = zipfile.ZipFile(wheel).read(entry_points).decode()
    for executable in launch_graph.EXECUTABLES.values():
        assert f"{executable} = " in text
    assert not any(n.startswith("launch/") for n in names)  # data, not a Python package


# --------------------------------------------------------------------------- launch file


class _Recorded:
    """A stand-in launch entity: remembers how it was built."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration(_Recorded):
    def perform(self, context: types.SimpleNamespace) -> str:
        return context.launch_configurations[self.args[0]]


def _stub_launch(monkeypatch: pytest.MonkeyPatch, prefix: pathlib.Path) -> None:
    """``launch`` and ``launch_ros`` modules that record the launch file's actions, and an
    ament index whose ``petcat`` prefix is ``prefix``."""
    def module(name: str, **attrs: object) -> None:
        m = types.ModuleType(name)
        m.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, m)

    module("ament_index_python")
    module("ament_index_python.packages",
           get_package_prefix=lambda package: str(prefix) if package == "petcat" else None)

    kinds = {k: type(k, (_Recorded,), {}) for k in (
        "LaunchDescription", "DeclareLaunchArgument", "EmitEvent", "ExecuteProcess", "LogInfo",
        "OpaqueFunction", "RegisterEventHandler", "SetEnvironmentVariable", "OnProcessExit",
        "Shutdown", "Node")}
    module("launch")
    module("launch.launch_description", LaunchDescription=kinds["LaunchDescription"])
    module("launch.actions", **{k: kinds[k] for k in (
        "DeclareLaunchArgument", "EmitEvent", "ExecuteProcess", "LogInfo", "OpaqueFunction",
        "RegisterEventHandler", "SetEnvironmentVariable")})
    module("launch.event_handlers", OnProcessExit=kinds["OnProcessExit"])
    module("launch.events", Shutdown=kinds["Shutdown"])
    module("launch.substitutions", LaunchConfiguration=_LaunchConfiguration)
    module("launch_ros")
    module("launch_ros.actions", Node=kinds["Node"])


@pytest.fixture(scope="module")
def prefix(tmp_path_factory) -> pathlib.Path:
    """An install prefix with lib/petcat/petcat_launch_plan, as colcon makes it (this
    checkout's planner, in this Python)."""
    root = tmp_path_factory.mktemp("prefix")
    planner = root / "lib" / "petcat" / launch_graph.LAUNCH_PLAN
    planner.parent.mkdir(parents=True)
    planner.write_text(f"#!/bin/sh\ncd {REPO} && exec {sys.executable} -m bringup.launch_graph "
                       '"$@"\n')
    planner.chmod(0o755)
    return root


def _load_launch_file(monkeypatch: pytest.MonkeyPatch, prefix: pathlib.Path
                      ) -> types.ModuleType:
    _stub_launch(monkeypatch, prefix)
    spec = importlib.util.spec_from_file_location("petcat_launch", LAUNCH_FILE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _launched(monkeypatch: pytest.MonkeyPatch, prefix: pathlib.Path, given: dict[str, str]):
    """(launch description entities, the actions its OpaqueFunction returns) for the
    launch arguments ``given`` on top of the declared defaults."""
    mod = _load_launch_file(monkeypatch, prefix)
    entities = mod.generate_launch_description().args[0]
    declared = {e.args[0]: e.kwargs["default_value"] for e in entities
                if type(e).__name__ == "DeclareLaunchArgument"}
    (opaque,) = [e for e in entities if type(e).__name__ == "OpaqueFunction"]
    context = types.SimpleNamespace(launch_configurations={**declared, **given})
    return entities, opaque.kwargs["function"](context, **opaque.kwargs.get("kwargs", {}))


def _as_started(action: object, held: bool) -> tuple[str, list[str], bool, bool] | None:
    kind = type(action).__name__
    kw = action.kwargs
    if kind == "Node" and "ros_arguments" in kw:
        return (kw["executable"], kw["ros_arguments"], kw["respawn"], held)
    if kind == "ExecuteProcess":  # python3 -m <module> --ros-args ...
        return (kw["cmd"][2], kw["cmd"][4:], kw["respawn"], held)
    return None


def _started(actions: list) -> list[tuple[str, list[str], bool, bool]]:
    """(executable or module, ROS arguments, respawn, started only after another process
    exits) of every node the actions start, in order."""
    out = []
    for a in actions:
        if type(a).__name__ == "RegisterEventHandler":
            out += [s for n in a.args[0].kwargs["on_exit"] if (s := _as_started(n, True))]
        elif s := _as_started(a, False):
            out.append(s)
    return out


def _expected(run_all_argv: list[str]) -> list[tuple[str, list[str], bool, bool]]:
    """What run_all.py starts for its own command line: ``python -m <module> --ros-args
    ...``, by the module's console script."""
    args = run_all.parse_args(run_all_argv)
    held = run_all.held_until_brain_ready(args)
    return [(launch_graph.EXECUTABLES.get(s.argv[2], s.argv[2]), s.argv[4:], s.respawn,
             s.name in held) for s in run_all.node_specs(args)]


def test_the_launch_file_imports_only_launch_and_the_standard_library():
    """ros2 launch runs it in the system's Python, without MuJoCo or PyTorch: it reaches
    the project through the petcat_launch_plan executable only."""
    allowed = {"__future__", "json", "os", "subprocess", "launch", "launch_ros",
               "ament_index_python"}
    tree = ast.parse(LAUNCH_FILE.read_text())
    tops = {(a.name if isinstance(n, ast.Import) else n.module).split(".")[0]
            for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))
            for a in (n.names if isinstance(n, ast.Import) else [n])}
    assert tops <= allowed, tops - allowed


def test_the_launch_file_names_the_helpers_as_launch_graph_does(monkeypatch, prefix):
    mod = _load_launch_file(monkeypatch, prefix)
    assert (mod.PACKAGE, mod.PLANNER, mod.WAIT_BRAIN_READY, mod.STOP_AFTER) == (
        launch_graph.PACKAGE, launch_graph.LAUNCH_PLAN, launch_graph.WAIT_BRAIN_READY,
        launch_graph.STOP_AFTER)


CASES = [
    ({}, []),
    ({"seed": "3", "clock": "lockstep"}, ["--seed", "3", "--clock", "lockstep"]),
    ({"no_brain": "true", "realtime_priority": "0"}, ["--no-brain", "--realtime-priority", "0"]),
    ({"personality": "kitten", "viewer": "true"}, ["--personality", "kitten", "--viewer"]),
    ({"no_sim": "true"}, ["--no-sim"]),
    ({"config": str(REPO / "bringup" / "config" / "default.yaml")},
     ["--config", str(REPO / "bringup" / "config" / "default.yaml")]),
]


@pytest.mark.parametrize(("given", "argv"), CASES, ids=[str(c[0]) for c in CASES])
def test_the_launch_file_starts_what_run_all_starts(monkeypatch, prefix, given, argv):
    _, actions = _launched(monkeypatch, prefix, given)
    started = _started(actions)
    assert started == _expected(argv)
    names = [s[0] for s in started]
    if not given:
        assert {"petcat_sim_node", "petcat_skills_node", "petcat_brain_node"} <= set(names)
    # each module run_all.py starts has its console script (ros2 run petcat <it> works)
    assert set(names) <= set(launch_graph.EXECUTABLES.values()), names
    # every ROS argument is a -p NAME:=VALUE or a --params-file, as run_all passes them
    for _, ros_arguments, _, _ in started:
        assert set(ros_arguments[::2]) <= {"-p", "--params-file"}


def test_lockstep_with_a_brain_holds_the_executor_until_the_brain_is_ready(monkeypatch, prefix):
    _, actions = _launched(monkeypatch, prefix, {"clock": "lockstep"})
    (waiter,) = [a for a in actions if type(a).__name__ == "Node"
                 and a.kwargs["executable"] == launch_graph.WAIT_BRAIN_READY]
    (handler,) = [a for a in actions if type(a).__name__ == "RegisterEventHandler"]
    assert handler.args[0].kwargs["target_action"] is waiter
    assert [n.kwargs["executable"] for n in handler.args[0].kwargs["on_exit"]] == [
        "petcat_skills_node"]
    _, realtime = _launched(monkeypatch, prefix, {})
    assert not [a for a in realtime if type(a).__name__ == "RegisterEventHandler"]


def test_duration_ends_the_launch_after_that_much_sim_time(monkeypatch, prefix):
    _, actions = _launched(monkeypatch, prefix, {"duration": "12.5"})
    (stopper,) = [a for a in actions if type(a).__name__ == "Node"
                  and a.kwargs["executable"] == launch_graph.STOP_AFTER]
    assert stopper.kwargs["arguments"] == ["--duration", "12.5"]
    (handler,) = [a for a in actions if type(a).__name__ == "RegisterEventHandler"]
    assert handler.args[0].kwargs["target_action"] is stopper
    assert type(handler.args[0].kwargs["on_exit"][0]).__name__ == "EmitEvent"
    _, no_sim = _launched(monkeypatch, prefix, {"duration": "3", "no_sim": "true"})
    assert [a.kwargs["arguments"] for a in no_sim if type(a).__name__ == "Node"
            and a.kwargs["executable"] == launch_graph.STOP_AFTER] == [
        ["--duration", "3.0", "--no-clock"]]


def test_launch_arguments_are_run_all_flags_and_bad_values_are_refused(monkeypatch, prefix,
                                                                       capsys):
    entities, _ = _launched(monkeypatch, prefix, {})
    declared = [e.args[0] for e in entities if type(e).__name__ == "DeclareLaunchArgument"]
    assert declared == list(launch_graph.LAUNCH_ARGUMENTS)
    with pytest.raises(SystemExit):
        run_all.parse_args(["--help"])
    usage = capsys.readouterr().out
    for name in declared:
        assert "--" + name.replace("_", "-") in usage, name
    for bad, reason in (({"clock": "sometimes"}, "invalid choice"),
                        ({"personality": "no_such_cat"}, "no_such_cat"),
                        ({"no_brain": "maybe"}, "use true or false")):
        with pytest.raises(RuntimeError, match=reason):  # the planner's reason, shown
            _launched(monkeypatch, prefix, bad)
    with pytest.raises(launch_graph.LaunchArgumentError, match="seeed"):
        launch_graph.run_all_argv({"seeed": "1"})


def test_the_launch_sets_run_all_s_environment_defaults_only_where_unset(monkeypatch, prefix):
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    entities, _ = _launched(monkeypatch, prefix, {})
    env = {e.args[0]: e.args[1] for e in entities
           if type(e).__name__ == "SetEnvironmentVariable"}
    assert env["ROS_DOMAIN_ID"] == run_all.DEFAULT_DOMAIN_ID
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE" not in env


@pytest.mark.ros
def test_the_launch_helpers_end_by_themselves(capsys):
    """petcat_stop_after on wall time (no sim) and petcat_wait_brain_ready without a brain
    (it gives up at its timeout, and the executor starts anyway, as with run_all.py)."""
    import time

    t0 = time.monotonic()
    assert launch_graph.stop_after_main(["--duration", "0.5", "--no-clock"]) == 0
    assert 0.5 <= time.monotonic() - t0 < 10
    assert launch_graph.wait_brain_ready_main(["--timeout", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "wall time" in out and "starting the skill executor anyway" in out


# --------------------------------------------------------------------------- real ROS 2


def _needs_jazzy() -> None:
    if not (JAZZY / "setup.bash").exists():
        pytest.skip(f"no system ROS 2 Jazzy ({JAZZY} does not exist): the colcon build and "
                    "ros2 launch check runs where one is installed")
    if importlib.util.find_spec("colcon_core") is None:
        pytest.skip("colcon is not importable from this Python (on a Jazzy machine: make a "
                    "venv with --system-site-packages after apt install "
                    "python3-colcon-common-extensions, as the Makefile does)")
    if shutil.which("bash") is None:
        pytest.skip("no bash to source the ROS 2 setup files")
    from importlib.metadata import version

    major = int(version("setuptools").split(".")[0])
    if not 77 <= major < 80:
        pytest.skip(f"setuptools {version('setuptools')} here: pyproject.toml's license = "
                    "\"MIT\" (PEP 639) needs setuptools >= 77 and colcon-core needs < 80 "
                    "(pip install 'setuptools>=77,<80' into this venv; "
                    "docs/ros2_workspace.md)")


@pytest.mark.slow
@pytest.mark.ros
@pytest.mark.timeout(900)
def test_colcon_build_and_ros2_launch_start_the_graph(tmp_path: pathlib.Path):
    """colcon build --symlink-install in a fresh workspace with this checkout as its only
    package, then ros2 launch petcat petcat.launch.py: /petcat/mode must appear."""
    _needs_jazzy()
    ws = tmp_path / "ws"
    (ws / "src").mkdir(parents=True)
    (ws / "src" / "petcat").symlink_to(REPO, target_is_directory=True)
    python = sys.executable  # colcon runs setup.py with it: the scripts' interpreter
    script = f"""
set -e
source {JAZZY}/setup.bash
cd {ws}
{python} -c "import sys; from colcon_core.command import main; sys.exit(main())" \\
    build --symlink-install --packages-select petcat --event-handlers console_direct+
source install/setup.bash
test -x install/petcat/lib/petcat/petcat_sim_node
test -x install/petcat/lib/petcat/petcat_launch_plan
test -f install/petcat/share/petcat/launch/petcat.launch.py
ros2 pkg executables petcat
ros2 launch petcat petcat.launch.py duration:=30 seed:=1 realtime_priority:=0 > launch.log 2>&1 &
launch_pid=$!
set +e
timeout 120 ros2 topic echo --once --qos-durability transient_local \\
    --qos-reliability reliable /petcat/mode std_msgs/msg/String
echo_rc=$?
kill -INT $launch_pid
wait $launch_pid
echo "launch exit $?"
cat launch.log | tail -40
exit $echo_rc
"""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=840,
                          env=env)
    out = proc.stdout[-6000:] + proc.stderr[-3000:]
    assert proc.returncode == 0, out
    assert "data:" in proc.stdout, out
    for executable in launch_graph.EXECUTABLES.values():
        assert executable in proc.stdout, out  # listed by ros2 pkg executables
