"""petcat_skills/cli.py: a script's command line from its dataclass of arguments."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from petcat_skills.cli import field_help, given_flags, parse_dataclass_args


@dataclass
class Args:
    """Arguments of a pretend script."""

    run_dir: str = "runs/x"  # where the 50% of outputs go
    steps: int = 10
    """env steps in all"""
    rate: float = 3e-4  # learning rate
    resume: bool = False  # continue from the checkpoint
    install: bool = True
    scene: str = field(default="flat", metadata={"choices": ("flat", "living_room")})


def test_help_is_the_trailing_comment_or_the_string_under_the_field():
    assert field_help(Args) == {"run_dir": "where the 50% of outputs go",
                                "steps": "env steps in all", "rate": "learning rate",
                                "resume": "continue from the checkpoint"}


def test_flags_parse_to_the_field_types_and_only_given_ones_are_returned():
    given, _ = given_flags(Args, ["--run-dir", "a", "--steps", "7", "--rate", "1e-3",
                                  "--no-install"])
    assert given == {"run_dir": "a", "steps": 7, "rate": 1e-3, "install": False}
    assert type(given["steps"]) is int and type(given["rate"]) is float
    args = parse_dataclass_args(Args, ["--resume"])
    assert args == Args(resume=True)
    assert parse_dataclass_args(Args, []) == Args()


def test_help_text_shows_docs_and_defaults(capsys):
    with pytest.raises(SystemExit):
        parse_dataclass_args(Args, ["--help"], "A pretend script.")
    out = " ".join(capsys.readouterr().out.split())
    assert "A pretend script." in out
    assert "--run-dir RUN_DIR where the 50% of outputs go (default 'runs/x')" in out
    assert "--install, --no-install (default yes)" in out


def test_a_bad_value_is_a_usage_error(capsys):
    for bad in (["--steps", "ten"], ["--scene", "moon"]):
        with pytest.raises(SystemExit) as err:
            parse_dataclass_args(Args, bad)
        assert err.value.code == 2 and bad[0] in capsys.readouterr().err
    assert parse_dataclass_args(Args, ["--scene", "living_room"]).scene == "living_room"
