"""``parse`` and ``as_property``: STL text in, a ``Property`` out, once.

Why this module exists: it is the one way in from text, and it makes sure
rtamt parses each property text only once in a session (``as_property``
caches), because an rtamt parse costs far more than anything the plugin does
with a property afterwards.

Parsing once: ``parse`` lexes and parses with rtamt once and keeps that rtamt
specification inside the Property; every rtamt-backed evaluator of the
property reuses it (setting its sampling period before each evaluation, which
is all the state offline evaluation has, so no ``reset()`` is needed).
Properties made by ``bounded()`` parse their re-printed text lazily, the first
time rtamt is actually needed.
"""

from __future__ import annotations

import functools

from pytest_cpsprop.errors import PropertyError

from .property import Property
from .rtamt_bridge import _convert, _identifiers, _load_rtamt, _rtamt_parse, _RtamtHandle


def parse(text: str) -> Property:
    """Parse an STL formula (rtamt syntax) into a ``Property``.

    Raises ``PropertyError`` quoting the formula with the position
    (line:column), a caret under it and a hint.
    """
    if not isinstance(text, str) or not text.strip():
        raise PropertyError(f"an STL property must be a non-empty string, got {text!r}")
    _load_rtamt()
    names = _identifiers(text)
    spec = _rtamt_parse(text, names)
    root = _convert(spec.ast.specs[0], text)
    return Property(text=text, identifiers=names, root=root, _rtamt=_RtamtHandle(spec))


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
