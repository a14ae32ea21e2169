"""Files generated from code and committed (default config, URDF): rewrite or check them."""

from __future__ import annotations

import pathlib


def write_or_check(path: pathlib.Path, text: str, check: bool, regenerate: str) -> int:
    """Write ``text`` to ``path``, or with ``check`` only compare: exit status 1 (naming the
    ``regenerate`` command) when the file is out of date."""
    current = path.read_text() if path.exists() else None
    if check:
        if current != text:
            print(f"{path} is out of date: run {regenerate}")
            return 1
        print(f"{path} is up to date")
        return 0
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    print(f"wrote {path} ({'unchanged' if current == text else 'updated'})")
    return 0
