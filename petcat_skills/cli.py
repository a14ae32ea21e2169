"""Command lines of the training, evaluation and tuning scripts from a dataclass of arguments
(CleanRL style): every field is a ``--flag`` (``run_dir`` -> ``--run-dir``), a bool field a
``--flag`` / ``--no-flag`` pair, and its help is the field's trailing ``# comment`` or the
string under it. ``field(default=..., metadata={"choices": (...)})`` limits a flag's values.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import io
import textwrap
import tokenize
from typing import Any, TypeVar

T = TypeVar("T")

_TYPES = {"int": int, "float": float, "str": str, "bool": bool}


def field_help(cls: type) -> dict[str, str]:
    """{field: its one-line doc} of a dataclass: the ``# comment`` on the field's line, else
    the string literal right under it ({} where the source cannot be read)."""
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    comments = {tok.start[0]: tok.string.lstrip("#").strip()
                for tok in tokenize.generate_tokens(io.StringIO(source).readline)
                if tok.type == tokenize.COMMENT}
    body = ast.parse(source).body[0].body
    docs = {}
    for stmt, nxt in zip(body, [*body[1:], None], strict=True):
        if not (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)):
            continue
        if stmt.end_lineno in comments:
            docs[stmt.target.id] = comments[stmt.end_lineno]
        elif (isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
              and isinstance(nxt.value.value, str)):
            docs[stmt.target.id] = nxt.value.value
    return docs


def _flag_type(f: dataclasses.Field) -> type:
    if isinstance(f.type, type):
        return f.type
    return _TYPES.get(str(f.type), type(f.default))


def given_flags(cls: type, argv: list[str] | None = None, description: str | None = None
                ) -> tuple[dict[str, Any], argparse.ArgumentParser]:
    """The fields of dataclass ``cls`` set on the command line ``argv`` (default
    ``sys.argv[1:]``), by field name, and the parser (for ``parser.error``)."""
    parser = argparse.ArgumentParser(description=description,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    docs = field_help(cls)
    for f in dataclasses.fields(cls):
        flag = f"--{f.name.replace('_', '-')}"
        kind = _flag_type(f)
        default = f.default if f.default is not dataclasses.MISSING else None
        shown = ("yes" if default else "no") if kind is bool else repr(default)
        help_text = f"{docs.get(f.name, '')} (default {shown})".strip().replace("%", "%%")
        if kind is bool:
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=None,
                                help=help_text)
        else:
            parser.add_argument(flag, type=kind, default=None, help=help_text,
                                choices=f.metadata.get("choices"))
    given = {k: v for k, v in vars(parser.parse_args(argv)).items() if v is not None}
    return given, parser


def parse_dataclass_args(cls: type[T], argv: list[str] | None = None,
                         description: str | None = None) -> T:
    """``cls`` with the fields the command line sets, the rest at their defaults."""
    given, _ = given_flags(cls, argv, description)
    return cls(**given)
