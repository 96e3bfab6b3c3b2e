"""Turns pydantic validation errors into lvox errors that name the field, the value and what was expected."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any, ClassVar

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


def _input_path(loc: tuple[Any, ...], data: Any) -> tuple[Any, ...]:
    """The location with union branch labels removed.

    pydantic puts the chosen member of a union into the location (``lights.0.point.intensity``,
    ``...transfer_function.inline.opacity``); those labels are not fields of the file. Walking the
    input alongside the location tells them apart: a label is a string that is not a key there.
    """
    if data is None:
        return loc
    out = []
    node = data
    for part in loc:
        if isinstance(node, dict) and isinstance(part, str):
            if part in node:
                out.append(part)
                node = node[part]
            continue  # a union label, not a field
        if isinstance(node, (list, tuple)) and isinstance(part, int):
            out.append(part)
            node = node[part] if 0 <= part < len(node) else None
            continue
        out.append(part)
        node = None
    return tuple(out)


def describe(error: pydantic.ValidationError, data: Any = None) -> str:
    """One line per problem: ``field: what is wrong (got VALUE)``.

    Pass the validated ``data`` so union labels are dropped from the field paths.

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
        loc = tuple(item["loc"])
        # A missing field is not in the input; keep its name after walking its parents.
        loc = _input_path(loc[:-1], data) + loc[-1:] if item["type"] == "missing" else _input_path(loc, data)
        msg = item["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        if item["type"] == "missing":
            lines.append(f"{field_path(loc)}: required field is missing")
        elif item["type"] == "extra_forbidden":
            lines.append(f"{field_path(loc)}: unknown field (check the spelling; got {_short_repr(item['input'])})")
        else:
            lines.append(f"{field_path(loc)}: {msg} (got {_short_repr(item.get('input'))})")
    unique = list(dict.fromkeys(lines))
    return unique[0] if len(unique) == 1 else "\n  " + "\n  ".join(unique)


class ValidatedModelMeta(type(pydantic.BaseModel)):
    """Metaclass that turns validation errors of direct construction (``Model(...)``) into the
    model's lvox error type. Nested validation does not pass through here, so field paths of a
    whole document stay intact."""

    def __call__(cls, *args, **kwargs):
        try:
            return super().__call__(*args, **kwargs)
        except pydantic.ValidationError as e:
            raise cls._error_type(f"invalid {cls.__name__}: {describe(e, kwargs)}") from None


class ValidatedModel(pydantic.BaseModel, metaclass=ValidatedModelMeta):
    """Base of lvox's data models: unknown fields are errors, assignments are validated, and
    both raise ``_error_type`` (an lvox error) rather than pydantic's own exception.

    Examples
    --------
    >>> from lvox.errors import SceneError
    >>> class Film(ValidatedModel):
    ...     _error_type = SceneError
    ...     width: int = 1
    >>> try:
    ...     Film().width = "wide"
    ... except SceneError as e:
    ...     print(e)
    invalid Film: width: Input should be a valid integer, unable to parse string as an integer (got 'wide')
    """

    model_config = pydantic.ConfigDict(extra="forbid", validate_assignment=True)
    _error_type: ClassVar[type[Exception]] = ValueError

    def __setattr__(self, name, value):
        try:
            super().__setattr__(name, value)
        except pydantic.ValidationError as e:
            raise self._error_type(f"invalid {type(self).__name__}: {describe(e, {name: value})}") from None


#: Deepest JSON nesting lvox parses (its own files nest fewer than 10 levels).
MAX_JSON_DEPTH = 200


def _json_depth(text: str) -> int:
    """Deepest bracket nesting outside strings, without recursion: a running sum over the brackets
    (numpy, so an 8 MB file of brackets takes milliseconds, not seconds)."""
    if text.count("[") + text.count("{") <= MAX_JSON_DEPTH:
        return 0  # too few openings to go past the limit: json.loads is safe
    import numpy as np

    step = np.zeros(256, np.int32)  # +1 for each opening bracket, -1 for each closing one
    step[list(b"[{")], step[list(b"]}")] = 1, -1
    codes = np.frombuffer(_JSON_STRING.sub('""', text).encode("utf-8"), dtype=np.uint8)
    return int(np.cumsum(step[codes]).max(initial=0))
_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')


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
    from lvox.io.files import read_text

    path = Path(path)
    text = read_text(path, what=what, error_type=error_type)
    return parse_json(text, error_type, path=path)


def parse_json(text: str, error_type: type[Exception], *, path=None) -> Any:
    """Parses JSON text, raising ``error_type`` (naming ``path``) on bad syntax or nesting deeper than
    :data:`MAX_JSON_DEPTH` (Python's parser would otherwise fail with RecursionError).

    Examples
    --------
    >>> from lvox.errors import SceneError
    >>> try:
    ...     parse_json("[" * 100000, SceneError, path="d.json")
    ... except SceneError as e:
    ...     print(e)
    d.json: JSON nested more than 200 levels deep; no lvox file is
    """
    depth = _json_depth(text)
    if depth > MAX_JSON_DEPTH:
        raise error_type(f"JSON nested more than {MAX_JSON_DEPTH} levels deep; no lvox file is", path=path)
    try:
        return json.loads(text)
    except RecursionError:  # a belt to the depth check's braces
        raise error_type("JSON nested too deeply to parse", path=path) from None
    except json.JSONDecodeError as e:
        raise error_type(f"line {e.lineno}, column {e.colno}: invalid JSON: {e.msg}", path=path) from None
    except ValueError as e:  # an integer of more than 4300 digits (Python's int-string limit)
        raise error_type(f"invalid JSON: {e}", path=path) from None
