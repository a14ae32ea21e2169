# petcat: two commands for a newcomer.
#   make run   - set everything up and start the cat (sim + skills + brain)
#   make test  - set everything up and run lint + the test suite
#
# With a system ROS 2 Jazzy sourced (source /opt/ros/jazzy/setup.bash) the venv sees the
# system rclpy and message packages and the ROS wheels are not installed (no second copy).

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.petcat-installed

ifeq ($(ROS_DISTRO),jazzy)
VENV_FLAGS := --system-site-packages
EXTRAS := dev,train,record,web
# colcon builds with this venv's setuptools: pyproject's SPDX license string needs >= 77,
# colcon-core wants < 80 (Jazzy's own is 68).
COLCON_SETUPTOOLS := "setuptools>=77,<80"
else
VENV_FLAGS :=
EXTRAS := ros,dev,train,record,web
endif

.PHONY: setup run test lint clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV_FLAGS) $(VENV)
	$(PY) -m pip install --quiet --upgrade pip $(COLCON_SETUPTOOLS)
	$(PY) -m pip install --quiet -e ".[$(EXTRAS)]"
	$(PY) -c "import rclpy, mujoco, torch, stable_baselines3; print('petcat: environment ready,', 'rclpy from', rclpy.__file__)"
	touch $@

setup: $(STAMP)

run: setup
	$(PY) bringup/run_all.py --duration 60 --seed 1

lint: setup
	$(PY) -m ruff check .

test: lint
	$(PY) -m pytest

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
