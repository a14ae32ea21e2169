"""The ROS 2 side of the package, for colcon (ament_python runs a setup.py). Everything else
(name, version, dependencies, Python packages, console scripts) is in pyproject.toml, and
``pip install -e .`` works as before.

This file adds what a ROS 2 package installs besides its Python code:

- the ament index marker, so that ``ros2 run`` and ``ros2 launch`` find the package;
- package.xml, the launch file and the default params file, under share/petcat;
- the console scripts, into lib/petcat, where ``ros2 run petcat <executable>`` and
  launch_ros look. pip ignores these two options: it writes the scripts into the
  environment's bin/ itself.

See docs/ros2_workspace.md.
"""

import pathlib

from setuptools import find_namespace_packages, setup

PACKAGE = "petcat"
SOURCE = pathlib.Path(__file__).resolve().parent


def pyproject_arguments() -> dict:
    """What pyproject.toml declares, as setup() arguments.

    ``colcon build --symlink-install`` runs ``setup.py develop`` in build/petcat. colcon
    links this file, the packages and the data files there, but not pyproject.toml, so
    setuptools would see a nameless project. (pip, and a plain colcon build, run in the
    checkout, where setuptools reads pyproject.toml itself.)"""
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib
    data = tomllib.loads((SOURCE / "pyproject.toml").read_text())
    project, tool = data["project"], data["tool"]["setuptools"]
    return {
        "name": project["name"],
        "version": project["version"],
        "description": project["description"],
        "python_requires": project["requires-python"],
        # pyproject.toml's packages.find finds namespace packages too (namespaces = true)
        "packages": find_namespace_packages(where=str(SOURCE),
                                            include=tool["packages"]["find"]["include"]),
        "package_data": tool.get("package-data", {}),
        "entry_points": {"console_scripts": [
            f"{name} = {target}" for name, target in project.get("scripts", {}).items()]},
    }


def literal_python_requires(dist: object) -> None:
    """Make ``dist``'s python_requires a plain string.

    colcon reads a package's setup() arguments by printing them with repr() and parsing
    the text back with ast.literal_eval (colcon-python-setup-py 0.2.9). setuptools keeps
    pyproject.toml's requires-python as a packaging SpecifierSet, and its repr,
    ``<SpecifierSet('>=3.10')>``, does not parse. The conversion happens after setup() has
    run its commands, so a build sees the real object."""
    for holder in (dist, getattr(dist, "metadata", None)):
        value = getattr(holder, "python_requires", None)
        if value is not None and not isinstance(value, str):
            holder.python_requires = str(value)


distribution = setup(
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", [f"launch/{PACKAGE}.launch.py"]),
        (f"share/{PACKAGE}/config", ["bringup/config/default.yaml"]),
    ],
    options={
        "develop": {"script_dir": f"$base/lib/{PACKAGE}"},
        "install": {"install_scripts": f"$base/lib/{PACKAGE}"},
    },
    **({} if pathlib.Path("pyproject.toml").is_file() else pyproject_arguments()),
)
literal_python_requires(distribution)
