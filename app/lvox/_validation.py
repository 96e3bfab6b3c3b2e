"""Turns pydantic validation errors into lvox errors that name the field, the value and what was expected."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pydantic


def field_path(loc: tuple[Any, ...]) -> str:
    """Dotted field path with list indices in brackets: ``volumes[0].transfer_function.opacity[2]``.

    Examples
    --------
    >>> field_path(("volumes", 0, "source", "path"))
    'volumes[0].source.path'
    """
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def _short_repr(value: Any, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def describe(error: pydantic.ValidationError) -> str:
    """One line per problem: ``field: what is wrong (got VALUE)``.

    Examples
    --------
    >>> from pydantic import BaseModel
    >>> class Film(BaseModel):
    ...     width: int
    >>> try:
    ...     Film(width="wide")
    ... except pydantic.ValidationError as e:
    ...     print(describe(e))
    width: Input should be a valid integer, unable to parse string as an integer (got 'wide')
    """
    lines = []
    for item in error.errors(include_url=False):
        # Tagged-union members add the tag to the location; drop function-validator noise.
        loc = tuple(p for p in item["loc"] if not (isinstance(p, str) and p.startswith("function-")))
        msg = item["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        if item["type"] == "missing":
            lines.append(f"{field_path(loc)}: required field is missing")
        elif item["type"] == "extra_forbidden":
            lines.append(f"{field_path(loc)}: unknown field (check the spelling; got {_short_repr(item['input'])})")
        else:
            lines.append(f"{field_path(loc)}: {msg} (got {_short_repr(item.get('input'))})")
    return "; ".join(lines) if len(lines) == 1 else "\n  " + "\n  ".join(lines)


def read_json(path: str | os.PathLike, error_type: type[Exception], what: str) -> Any:
    """Reads a JSON document, raising ``error_type`` naming the file, line and column on bad syntax.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from lvox.errors import SceneError
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "s.json"); _ = p.write_text('{"a": 1}')
    ...     read_json(p, SceneError, "scene")
    {'a': 1}
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error_type(f"no such {what} file", path=path) from None
    except IsADirectoryError:
        raise error_type(f"is a directory, expected a {what} file (.json)", path=path) from None
    except UnicodeDecodeError as e:
        raise error_type(f"not a text file (byte {e.start} is not UTF-8); expected a {what} in JSON", path=path) from None
    except OSError as e:
        raise error_type(f"cannot read: {e.strerror}", path=path) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise error_type(f"line {e.lineno}, column {e.colno}: invalid JSON: {e.msg}", path=path) from None
