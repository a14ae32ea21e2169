"""models/MANIFEST.json: the integrity record of every trained artifact.

A model file is only ever opened after its sha256 matches the manifest entry, because
Stable-Baselines3 zips unpickle code and a TorchScript file runs code too. Errors name the
file and the exact command that rebuilds it.
"""

from __future__ import annotations

import hashlib
import json
import pathlib
from typing import Any

MODELS_DIR = pathlib.Path(__file__).resolve().parents[1] / "models"
MANIFEST_NAME = "MANIFEST.json"


class ModelIntegrityError(RuntimeError):
    """A model file is missing, unlisted or does not match its recorded sha256."""


def sha256_of(path: pathlib.Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def read_manifest(models_dir: pathlib.Path = MODELS_DIR) -> dict[str, Any]:
    path = models_dir / MANIFEST_NAME
    if not path.exists():
        return {"models": {}}
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ModelIntegrityError(
            f"{path} does not parse as JSON ({exc}); restore it from git"
        ) from None
    if not isinstance(data.get("models"), dict):
        raise ModelIntegrityError(f"{path} has no 'models' table; restore it from git")
    return data


def verified_path(name: str, models_dir: pathlib.Path = MODELS_DIR) -> pathlib.Path:
    """Path of ``models/<name>`` after checking it against the manifest, or raise. To load
    the file, use ``verified_bytes``: the bytes it checks are the bytes you load."""
    _check(name, models_dir, None)
    return models_dir / name


def verified_bytes(name: str, models_dir: pathlib.Path = MODELS_DIR) -> bytes:
    """The contents of ``models/<name>``, read once and checked against the manifest (so a
    file swapped between the check and the load is never loaded), or raise."""
    path = models_dir / name
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        _check(name, models_dir, None)  # raises: missing (or unlisted)
        raise ModelIntegrityError(f"model file {path} vanished while it was read") from None
    _check(name, models_dir, data)
    return data


def _check(name: str, models_dir: pathlib.Path, data: bytes | None) -> None:
    entry = read_manifest(models_dir)["models"].get(name)
    path = models_dir / name
    rebuild = (entry or {}).get("command", f"see README 'Retraining' for {name}")
    if not path.exists():
        raise ModelIntegrityError(f"model file {path} is missing; rebuild it with: {rebuild}")
    if entry is None:
        raise ModelIntegrityError(
            f"model file {path} is not listed in {models_dir / MANIFEST_NAME}; refusing to load "
            "an unrecorded artifact (retrain it with its training script, which records it)"
        )
    actual = sha256_of(path) if data is None else hashlib.sha256(data).hexdigest()
    if actual != entry.get("sha256"):
        raise ModelIntegrityError(
            f"model file {path} has sha256 {actual[:12]}..., the manifest records "
            f"{str(entry.get('sha256'))[:12]}...: the file is tampered or truncated. Restore it "
            f"with `git checkout -- models/{name}` or rebuild it with: {rebuild}"
        )


def record(
    name: str,
    entry: dict[str, Any],
    models_dir: pathlib.Path = MODELS_DIR,
) -> dict[str, Any]:
    """Add or replace the manifest entry of ``models/<name>`` (sha256 computed here)."""
    data = read_manifest(models_dir)
    full = {"sha256": sha256_of(models_dir / name), **entry}
    data["models"][name] = full
    (models_dir / MANIFEST_NAME).write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    return full
