"""``parse`` and ``as_property``: STL text in, a ``Property`` out, once.

Why this module exists: it is the one way in from text.  The parsing itself
is ``syntax`` (our own parser, standard library only, so loading and parsing
never import rtamt, antlr4 or numpy); ``as_property`` caches, so each
property text of a session is parsed once.  rtamt, where the rtamt backend
is asked for, parses the printed tree lazily, at most once per property
(``rtamt_bridge._RtamtHandle``).
"""

from __future__ import annotations

import functools

from pytest_cpsprop.errors import PropertyError

from .property import Property
from .syntax import parse_formula


def parse(text: str) -> Property:
    """Parse an STL formula (rtamt's syntax, plus ``=>``, ``&&``, ``||`` and
    arithmetic with the usual precedence) into a ``Property``.

    Raises ``PropertyError`` quoting the formula with the position
    (line:column), a caret under it and a hint.
    """
    if not isinstance(text, str) or not text.strip():
        raise PropertyError(f"an STL property must be a non-empty string, got {text!r}")
    root, names = parse_formula(text)
    return Property(text=text, identifiers=names, root=root)


@functools.lru_cache(maxsize=512)
def _parse_cached(text: str) -> Property:
    return parse(text)


def as_property(spec: str | Property) -> Property:
    """``spec`` itself if it is a Property, else the (cached) parse of it."""
    if isinstance(spec, Property):
        return spec
    if isinstance(spec, str):
        return _parse_cached(spec)
    raise PropertyError(f"expected an STL formula string or a Property, got {type(spec).__name__}")
