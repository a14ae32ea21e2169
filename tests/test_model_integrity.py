"""Model files are checked against models/MANIFEST.json before anything opens them (issue 8,
item 5): a tampered, truncated, padded, missing or unlisted brain.zip, brain_icm.pt,
walk.pt, crouch.pt or velocity_estimator.pt is refused before it is unpickled or loaded,
with an error that names the file and the command that rebuilds it; a brain.zip carrying a
pickle payload never runs it. The nodes: the brain with ``policy:=trained`` exits 2 with
that error, with the default ``policy:=auto`` it says so and decides uniformly at random
(documented in petcat_brain/params.py); the skill executor holds stay and says why when
walk.pt is tampered.

Works on copies of the committed models in a temporary folder; models/ is never touched.
Bad policy metadata (the contract check after the sha256 one) is tests/test_policy.py's.
"""

from __future__ import annotations

import base64
import json
import os
import pathlib
import pickle
import shutil
import signal
import subprocess
import sys
import time
import zipfile

import numpy as np
import pytest
from helpers import REPO

from petcat_runtime import manifest
from petcat_runtime.manifest import ModelIntegrityError
from petcat_tools import fuzz

MODELS = ("brain.zip", "brain_icm.pt", "walk.pt", "crouch.pt", "velocity_estimator.pt")
DAMAGES = ("flipped_byte", "truncated", "padded", "missing", "unlisted")


@pytest.fixture
def models_copy(tmp_path) -> pathlib.Path:
    """A copy of models/ (the four model files and the manifest) that verifies as it is."""
    target = tmp_path / "models"
    target.mkdir()
    shutil.copy2(manifest.MODELS_DIR / manifest.MANIFEST_NAME, target)
    for name in MODELS:
        try:
            manifest.verified_path(name)
        except ModelIntegrityError as exc:
            pytest.skip(f"the committed {name} does not verify, so there is nothing intact "
                        f"to damage: {exc}")
        shutil.copy2(manifest.MODELS_DIR / name, target)
    return target


def _command(models_dir: pathlib.Path, name: str) -> str:
    return manifest.read_manifest(models_dir)["models"][name]["command"]


def _damage(models_dir: pathlib.Path, name: str, damage: str) -> None:
    path = models_dir / name
    data = path.read_bytes()
    if damage == "flipped_byte":
        i = len(data) // 2
        path.write_bytes(data[:i] + bytes([data[i] ^ 0x01]) + data[i + 1:])
    elif damage == "truncated":
        path.write_bytes(data[: len(data) - 100])
    elif damage == "padded":
        path.write_bytes(data + b"\0" * 16)
    elif damage == "missing":
        path.unlink()
    elif damage == "unlisted":
        table = json.loads((models_dir / manifest.MANIFEST_NAME).read_text())
        del table["models"][name]
        (models_dir / manifest.MANIFEST_NAME).write_text(json.dumps(table))


def _load(name: str, models_dir: pathlib.Path) -> object:
    """What the project loads each model with."""
    if name == "brain.zip":
        from petcat_brain.brain_core import load_policy

        policy, _ = load_policy("trained", models_dir=models_dir)
        return policy
    if name == "brain_icm.pt":
        from petcat_brain.evaluate import load_icm

        return load_icm(models_dir)
    if name == "velocity_estimator.pt":
        from petcat_skills.velocity_estimator import load_estimator

        return load_estimator(name, models_dir)
    from petcat_skills.policy import load_policy

    return load_policy(name, models_dir)


@pytest.fixture
def openers(monkeypatch) -> list[str]:
    """Every way a model file gets opened, recording the call instead of opening anything."""
    import stable_baselines3
    import torch

    opened: list[str] = []

    def refuse(what: str):
        def opener(*args, **_kwargs):
            opened.append(f"{what}({args[0] if args else ''})")
            raise AssertionError(f"{what} was called on a file that failed its check")
        return opener

    monkeypatch.setattr(torch.jit, "load", refuse("torch.jit.load"))
    monkeypatch.setattr(torch, "load", refuse("torch.load"))
    monkeypatch.setattr(stable_baselines3.PPO, "load", refuse("PPO.load"))
    return opened


@pytest.mark.parametrize("damage", DAMAGES)
@pytest.mark.parametrize("name", MODELS)
def test_a_damaged_model_is_refused_before_it_is_opened(models_copy, openers, name, damage):
    command = _command(models_copy, name)
    _damage(models_copy, name, damage)
    with pytest.raises(ModelIntegrityError) as caught:
        _load(name, models_copy)
    message = str(caught.value)
    assert str(models_copy / name) in message
    assert not openers, f"opened before the check failed: {openers}"
    if damage == "missing":
        assert f"is missing; rebuild it with: {command}" in message
    elif damage == "unlisted":
        assert "not listed" in message and "refusing to load" in message
        assert "retrain it with its training script" in message
    else:
        assert "tampered or truncated" in message and command in message
        assert f"git checkout -- models/{name}" in message


@pytest.mark.parametrize("name", MODELS)
def test_the_bytes_that_are_checked_are_the_bytes_that_are_loaded(models_copy, monkeypatch,
                                                                    name):
    """A file swapped for a tampered one right after its check is never loaded: the loaders
    take the checked bytes from ``manifest.verified_bytes``, they do not read the file again."""
    real_check = manifest._check
    swapped: list[str] = []

    def check_then_swap(model: str, models_dir: pathlib.Path, data: bytes | None) -> None:
        real_check(model, models_dir, data)
        if model == name:  # an attacker wins the race: the file changes after the check
            _damage(models_dir, name, "truncated")
            swapped.append(model)

    monkeypatch.setattr(manifest, "_check", check_then_swap)
    loaded = _load(name, models_copy)
    if name == "brain.zip":
        loaded.act(np.zeros(15, np.float32))  # the SB3 model loads in a thread: wait for it
    assert swapped == [name]
    assert len((models_copy / name).read_bytes()) < len(
        (manifest.MODELS_DIR / name).read_bytes()), "the file on disk is the tampered one"


def test_the_intact_copies_load(models_copy):
    """The control: the same loaders open the undamaged copies."""
    policy = _load("brain.zip", models_copy)
    assert policy.act(np.zeros(15, dtype=np.float32)) in range(5)
    assert set(_load("brain_icm.pt", models_copy)) == {"model", "optimizer"}
    for name in ("walk.pt", "crouch.pt"):
        assert _load(name, models_copy).metadata.skill == name.removesuffix(".pt")
    assert _load("velocity_estimator.pt", models_copy).module is not None


class _Payload:
    """Unpickling this creates ``path``: stand-in for code an attacker runs."""

    def __init__(self, path: pathlib.Path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def _payload_zip(path: pathlib.Path, marker: pathlib.Path) -> None:
    """An SB3-style archive whose 'data' holds a cloudpickled object, as PPO.load reads it."""
    blob = base64.b64encode(pickle.dumps(_Payload(marker))).decode()
    data = {"policy_class": {":type:": "<class 'type'>", ":serialized:": blob}}
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", json.dumps(data))


def test_a_brain_zip_with_a_pickle_payload_is_refused_and_the_payload_never_runs(
        models_copy, tmp_path):
    from stable_baselines3 import PPO

    from petcat_brain.brain_core import RandomPolicy, load_policy

    marker = tmp_path / "payload_ran"
    _payload_zip(models_copy / "brain.zip", marker)
    with pytest.raises(ModelIntegrityError, match="tampered or truncated"):
        load_policy("trained", models_dir=models_copy)
    policy, warning = load_policy("auto", models_dir=models_copy)
    assert isinstance(policy, RandomPolicy) and "tampered" in warning
    assert not marker.exists(), "the payload ran"
    # The payload is real: SB3 runs it when nothing checks the file first.
    with pytest.raises(Exception):  # noqa: B017 - whatever SB3 makes of the rest
        PPO.load(str(models_copy / "brain.zip"), device="cpu")
    assert marker.exists()


# --------------------------------------------------------------------------- nodes


def _tree_with_models(tmp_path: pathlib.Path, models_dir: pathlib.Path) -> dict[str, str]:
    """An environment whose petcat_runtime (a copy, first on PYTHONPATH) finds its models in
    ``models_dir``: the nodes have no models path parameter for the brain, and models/ is
    not ours to damage. Everything else is imported from the project as usual."""
    tree = tmp_path / "tree"
    shutil.copytree(REPO / "petcat_runtime", tree / "petcat_runtime",
                    ignore=shutil.ignore_patterns("__pycache__"))
    (tree / "models").symlink_to(models_dir, target_is_directory=True)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tree), *filter(None, [env.get("PYTHONPATH")])])
    return env


@pytest.mark.ros
def test_the_brain_node_exits_2_naming_the_file_on_a_tampered_model(models_copy, tmp_path):
    command = _command(models_copy, "brain.zip")
    _damage(models_copy, "brain.zip", "flipped_byte")
    env = _tree_with_models(tmp_path, models_copy)
    out = subprocess.run([sys.executable, "-m", "petcat_brain", "--ros-args", "-p",
                          "policy:=trained"], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=90)
    text = out.stdout + out.stderr
    assert out.returncode == 2, text
    assert "petcat_brain: model file" in text and "brain.zip" in text, text
    assert "tampered or truncated" in text and command in text, text


@pytest.mark.ros
def test_the_brain_node_falls_back_to_random_and_says_why_by_default(models_copy, tmp_path):
    _damage(models_copy, "brain.zip", "truncated")
    env = _tree_with_models(tmp_path, models_copy)
    log = tmp_path / "brain.log"
    with log.open("w") as sink:
        proc = subprocess.Popen([sys.executable, "-m", "petcat_brain"], cwd=tmp_path, env=env,
                                stdout=sink, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 60
        while "policy: uniform-random" not in log.read_text():
            assert proc.poll() is None, log.read_text()
            assert time.monotonic() < deadline, log.read_text()
            time.sleep(0.2)
        time.sleep(1.0)
        assert proc.poll() is None, log.read_text()  # still running
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    text = log.read_text()
    assert "no verified trained brain" in text and "tampered or truncated" in text, text
    assert "UNIFORM-RANDOM" in text and "scripts/train_brain.py" in text, text
    assert proc.returncode == 0, text


def test_the_executor_holds_stay_and_says_why_when_walk_pt_is_tampered(models_copy):
    from petcat_msgs_py.types import SkillId
    from petcat_skills.executor import SkillExecutorCore

    command = _command(models_copy, "walk.pt")
    _damage(models_copy, "walk.pt", "flipped_byte")
    core = SkillExecutorCore(models_dir=models_copy)
    assert core.preload_policies() == ["crouch"]  # the intact one still loads
    core.update_state(fuzz.default_reference(), 0.0)
    core.request_skill(SkillId.WALK)
    warnings: list[str] = []
    for i in range(5):
        out = core.tick(0.02 * i)
        warnings += out.warnings
        core.update_state(fuzz.default_reference(), 0.02 * (i + 1))
    assert out.active_skill == "stay"
    text = " ".join(warnings)
    assert "policy not installed: walk needs a verified models/walk.pt" in text, warnings
    assert "tampered or truncated" in text and command in text and "holding stay" in text
    assert "tampered" in core.stats.policy_missing["walk"]
