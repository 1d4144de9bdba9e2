"""File-name patterns of a manifest (``images: image-{i}.png``), filled in without ``str.format``.

A pattern is text with fields that the indices fill in. ``str.format`` would evaluate any field a manifest holds
(``{i.__class__}``, ``{0}``), so patterns are parsed here and only these forms are allowed:

- ``{i}``: the index as written in ``indices`` (an integer, or a string such as ``left_03``);
- ``{i:0Nd}``, N from 1 to 9: an integer index zero-padded to N digits (``{i:03d}`` gives ``007``);
- ``{{`` and ``}}``: a literal brace.

Anything else between braces is refused, naming the manifest key (docs/datasets.md, "File-name patterns").
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from graphcal.errors import GraphcalError

__all__ = ["Pattern", "parse_pattern", "fill_all", "ALLOWED_FIELDS"]

#: The fields a pattern may hold, for messages and docs.
ALLOWED_FIELDS = "{i} or {i:0Nd} (an integer zero-padded to N digits, e.g. {i:03d}); a literal brace is {{ or }}"

_FIELD = re.compile(r"\{i(?::0([1-9])d)?\}")


@dataclass(frozen=True)
class Pattern:
    """A parsed pattern: literal text and fields, in order.

    ``parts`` holds ``str`` for literal text and ``int`` for a field: 0 for ``{i}``, N for ``{i:0Nd}``.
    """

    text: str
    parts: tuple

    @property
    def fields(self) -> int:
        return sum(1 for p in self.parts if isinstance(p, int))

    def fill(self, index: Any, error: Callable[[str], GraphcalError]) -> str:
        """The pattern with every field filled by ``index``; ``error(problem)`` builds the error for a bad index
        (an integer is needed for ``{i:0Nd}``; booleans, floats and lists are no index)."""
        if isinstance(index, bool) or not isinstance(index, (int, str)):
            raise error(f"an index must be an integer or a string, got {index!r}")
        out = []
        for part in self.parts:
            if isinstance(part, str):
                out.append(part)
            elif part == 0:
                out.append(index if isinstance(index, str) else str(int(index)))
            elif isinstance(index, int) and index >= 0:
                out.append(str(int(index)).zfill(part))  # (no format(): nothing of the index's class runs)
            else:
                raise error(f"{{i:0{part}d}} in {self.text!r} needs integers >= 0, got {index!r}")
        return "".join(out)

    def regex(self) -> re.Pattern:
        """A regular expression matching the pattern's fillings with integer indices (each field ``(\\d+)``)."""
        return re.compile("".join(re.escape(p) if isinstance(p, str) else r"(\d+)" for p in self.parts) + r"\Z")

    def match(self, text: str) -> int | None:
        """The integer index whose filling is ``text``, or None."""
        m = self.regex().match(text)
        if m is None:
            return None
        value = int(m.group(1))
        return value if self.fill(value, ValueError) == text else None  # (every field, padded alike)


def parse_pattern(text: str, error: Callable[[str], GraphcalError]) -> Pattern:
    """Parse a pattern; ``error(problem)`` builds the error naming the manifest key.

    Raises
    ------
    GraphcalError
        From ``error``: a field other than the allowed ones, an unmatched brace, or no field at all.
    """
    parts: list = []
    literal: list[str] = []
    k = 0
    while k < len(text):
        c = text[k]
        if text.startswith("{{", k) or text.startswith("}}", k):
            literal.append(c)
            k += 2
            continue
        if c == "{":
            m = _FIELD.match(text, k)
            if m is None:
                end = text.find("}", k)
                field = text[k : end + 1] if end >= 0 else text[k:]
                raise error(f"{field!r} in {text!r} is not an allowed field: a pattern holds {ALLOWED_FIELDS}")
            if literal:
                parts.append("".join(literal))
                literal = []
            parts.append(int(m.group(1) or 0))
            k = m.end()
            continue
        if c == "}":
            raise error(f"a single '}}' in {text!r}: a pattern holds {ALLOWED_FIELDS}")
        literal.append(c)
        k += 1
    if literal:
        parts.append("".join(literal))
    pattern = Pattern(text, tuple(parts))
    if pattern.fields == 0:
        raise error(f"must be a list of paths or a pattern with {{i}}, got {text!r}")
    return pattern


def fill_all(pattern: Pattern, indices: Sequence, error: Callable[[str], GraphcalError]) -> list[str]:
    """The pattern filled with each index, in order."""
    return [pattern.fill(i, error) for i in indices]
