"""YAML and JSON documents parsed strictly: a duplicate key, a NUL byte or an alias bomb is an error naming the file.

PyYAML's ``safe_load`` keeps the last of two equal keys without a word (``unit: m`` then ``unit: mm``: which one
did the user mean?), stops at a NUL byte with a ``ReaderError`` that names no file, and expands anchors and
aliases without bound. :func:`parse_yaml` and :func:`parse_json` refuse all three with a
:class:`~graphcal.errors.FileFormatError` naming the file and the line. Tags that construct Python objects
(``!!python/object``) are refused as ``safe_load`` refuses them.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import yaml

from graphcal.errors import FileFormatError

__all__ = ["parse_yaml", "parse_json", "check_text"]

# More aliases than any hand-written file uses; a "billion laughs" document needs thousands.
_MAX_ALIASES = 1000
_MERGE_TAG = "tag:yaml.org,2002:merge"


class _UniqueKeys:
    """A PyYAML constructor's ``construct_mapping`` that refuses a key given twice in one mapping."""

    def construct_mapping(self, node, deep=False):  # noqa: ANN001 - PyYAML's signature
        if isinstance(node, yaml.MappingNode):
            first_line: dict = {}
            for key_node, _ in node.value:
                # Keys merged in with '<<' may be overridden by the mapping's own keys: that is YAML, not a slip.
                if key_node.tag == _MERGE_TAG or not isinstance(key_node, yaml.ScalarNode):
                    continue
                key = self.construct_object(key_node)
                try:
                    seen = key in first_line
                except TypeError:  # an unhashable key: PyYAML refuses it below
                    continue
                if seen:
                    raise yaml.constructor.ConstructorError(
                        None,
                        None,
                        f"key {key!r} is given twice (first on line {first_line[key]}); which one is meant?",
                        key_node.start_mark,
                    )
                first_line[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep)


class _StrictLoader(_UniqueKeys, yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses duplicate keys in a mapping and more than ``_MAX_ALIASES`` aliases."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self._aliases = 0

    def compose_node(self, parent, index):  # noqa: ANN001 - PyYAML's signature
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > _MAX_ALIASES:
                event = self.peek_event()
                raise yaml.composer.ComposerError(
                    None, None, f"more than {_MAX_ALIASES} aliases (*name): refused", event.start_mark
                )
        return super().compose_node(parent, index)


# The same reading through libyaml's C parser, ten times faster (a data set of 20 pose files: ~30 ms less). Its
# composer is C: the aliases are counted on the composed nodes instead (each alias is one more reference to a node).
# A document it does not read cleanly is read again by _StrictLoader, whose errors the messages are made of.
_FastStrictLoader = None
if getattr(yaml, "__with_libyaml__", False):

    class _FastStrictLoader(_UniqueKeys, yaml.CSafeLoader):  # type: ignore[no-redef]
        """``yaml.CSafeLoader`` that refuses duplicate keys (the alias count: :func:`_aliases`)."""


# YAML 1.1 (PyYAML) reads 1e-3 and 25e3 as strings: its floats need a dot. Manifests are written by people who
# expect YAML 1.2 and JSON, where both are numbers: resolve them as floats.
_EXPONENT_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$")
for _loader in (_StrictLoader, _FastStrictLoader):
    if _loader is not None:
        _loader.add_implicit_resolver("tag:yaml.org,2002:float", _EXPONENT_FLOAT, list("-+0123456789"))


def check_text(raw: bytes, path: Path) -> str:
    """The UTF-8 text of a document's bytes, refusing NUL bytes and other encodings with the line named."""
    if b"\0" in raw:
        line = raw.count(b"\n", 0, raw.index(b"\0")) + 1
        raise FileFormatError(path, "holds a NUL byte (a binary file, or one damaged on the way?)", line=line)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise FileFormatError(
            path, f"is not UTF-8 text (byte 0x{raw[exc.start]:02x}): save it as UTF-8", line=line
        ) from None


def parse_yaml(text: str, path: Path) -> Any:
    """One YAML document, parsed strictly (see the module docstring).

    Raises
    ------
    FileFormatError
        Naming ``path`` and the 1-based line: not valid YAML, a key given twice, a tag that is not plain data,
        too many aliases, a character YAML does not allow.
    """
    if _FastStrictLoader is not None and not yaml.reader.Reader.NON_PRINTABLE.search(text):
        try:
            return _parse_fast(text)
        except Exception:  # noqa: BLE001,S110 - refused or not read: _StrictLoader below says why, in its words
            pass
    loader = None
    try:
        loader = _StrictLoader(text)  # (a str is checked for characters YAML refuses here: ReaderError)
        return loader.get_single_data()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        raise FileFormatError(path, f"is not valid YAML: {exc.problem or exc.context}", line=line) from None
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, exc.position) + 1 if isinstance(exc.position, int) else None
        raise FileFormatError(
            path, f"is not valid YAML: character {exc.character!r} is not allowed", line=line
        ) from None
    except yaml.YAMLError as exc:
        raise FileFormatError(path, f"is not valid YAML: {exc}") from None
    except RecursionError:
        raise FileFormatError(path, "is not valid YAML: nested too deeply") from None
    finally:
        if loader is not None:
            loader.dispose()


class _Refused(Exception):
    """The fast reading found more than ``_MAX_ALIASES`` aliases."""


def _parse_fast(text: str) -> Any:
    """:func:`parse_yaml`'s document read with :data:`_FastStrictLoader`; raises on anything it refuses."""
    loader = _FastStrictLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:  # an empty document
            return None
        if _aliases(node) > _MAX_ALIASES:
            raise _Refused
        return loader.construct_document(node)
    finally:
        loader.dispose()


def _aliases(root) -> int:  # noqa: ANN001 - a yaml.Node
    """How many aliases a composed document holds: the references to a node beyond its first (each node is visited
    once, so a "billion laughs" document is counted, not expanded)."""
    seen: set[int] = set()
    count = 0
    stack = [root]
    while stack:
        node = stack.pop()
        if id(node) in seen:
            count += 1
            continue
        seen.add(id(node))
        if isinstance(node, yaml.SequenceNode):
            stack.extend(node.value)
        elif isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                stack.extend((key, value))
    return count


def _pairs(path: Path):
    def hook(pairs: list) -> dict:
        out: dict = {}
        for key, value in pairs:
            if key in out:
                raise FileFormatError(path, f"is not valid JSON: key {key!r} is given twice in one object")
            out[key] = value
        return out

    return hook


def _constant(path: Path):
    def refuse(name: str):
        raise FileFormatError(path, f"is not valid JSON: {name} is not a JSON number")

    return refuse


def parse_json(text: str, path: Path) -> Any:
    """A JSON document, parsed strictly: duplicate keys and ``NaN`` / ``Infinity`` are refused.

    Raises
    ------
    FileFormatError
        Naming ``path`` (and the line of a syntax error).
    """
    try:
        return json.loads(text, object_pairs_hook=_pairs(path), parse_constant=_constant(path))
    except json.JSONDecodeError as exc:
        raise FileFormatError(path, f"is not valid JSON: {exc.msg}", line=exc.lineno) from None
    except RecursionError:
        raise FileFormatError(path, "is not valid JSON: nested too deeply") from None
