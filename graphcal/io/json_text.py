"""Indented JSON text as ``json.dumps(doc, indent=N, allow_nan=False, ensure_ascii=False)`` writes it, faster.

With an ``indent`` the standard library encodes in Python, one generator step per value (its C encoder has no
indent); a result.json of 8 images (100 kB, 34,000 numbers) took about 5 ms. :func:`dumps_indented` writes the
same characters by joining strings, a list of floats in one join. Whatever it does not know for sure (a NaN or an
infinity, a key that is not a string, a value that is no JSON type, a recursion deeper than a document has) it
leaves to ``json.dumps`` itself, which then gives its own text or its own error.
"""

from __future__ import annotations

import json
import math
from json.encoder import encode_basestring
from typing import Any

__all__ = ["dumps_indented"]

_FLOATS = {float}
# Nesting this deep is no document of graphcal's: json.dumps takes over (and reports a circular reference).
_DEEPEST = 100


class _Unsure(Exception):
    """A value :func:`dumps_indented` leaves to ``json.dumps``."""


def dumps_indented(document: Any, indent: int = 1) -> str:
    """``json.dumps(document, indent=indent, allow_nan=False, ensure_ascii=False)``, the same text.

    Raises
    ------
    ValueError
        A NaN or an infinity (json.dumps's error), TypeError a value that is no JSON type (json.dumps's).
    """
    try:
        parts: list[str] = []
        _encode(document, parts, 0, " " * indent)
        return "".join(parts)
    except _Unsure:
        return json.dumps(document, indent=indent, allow_nan=False, ensure_ascii=False)


def _float(value: float) -> str:
    if value != value or value in (math.inf, -math.inf):
        raise _Unsure
    return float.__repr__(value)


def _scalar(value: Any) -> str:
    """A string, number, true, false or null as json writes it."""
    if isinstance(value, str):
        return encode_basestring(value)
    if value is None:
        return "null"
    if value is True:
        return "true"
    if value is False:
        return "false"
    if isinstance(value, int):
        return int.__repr__(value)
    if isinstance(value, float):
        return _float(value)
    raise _Unsure


def _encode(value: Any, parts: list[str], level: int, step: str) -> None:
    if isinstance(value, (list, tuple)):
        if not value:
            parts.append("[]")
            return
        if level >= _DEEPEST:
            raise _Unsure
        inner = "\n" + step * (level + 1)
        if set(map(type, value)) == _FLOATS:  # plain floats: their repr is json's, but for NaN and infinities
            text = ("," + inner).join(map(float.__repr__, value))
            if "n" in text:  # ('nan', 'inf': no finite float's repr has an n)
                raise _Unsure
            parts.append("[" + inner + text + "\n" + step * level + "]")
            return
        parts.append("[")
        first = True
        for v in value:
            parts.append(inner if first else "," + inner)
            first = False
            if isinstance(v, (list, tuple, dict)):
                _encode(v, parts, level + 1, step)
            else:
                parts.append(_scalar(v))
        parts.append("\n" + step * level + "]")
    elif isinstance(value, dict):
        if not value:
            parts.append("{}")
            return
        if level >= _DEEPEST:
            raise _Unsure
        inner = "\n" + step * (level + 1)
        parts.append("{")
        first = True
        for k, v in value.items():
            if not isinstance(k, str):  # (json turns numbers and None into keys of its own spelling)
                raise _Unsure
            parts.append((inner if first else "," + inner) + encode_basestring(k) + ": ")
            first = False
            if isinstance(v, (list, tuple, dict)):
                _encode(v, parts, level + 1, step)
            else:
                parts.append(_scalar(v))
        parts.append("\n" + step * level + "}")
    else:
        parts.append(_scalar(value))
