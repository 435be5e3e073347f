"""What a store file parsed to, kept across sessions in pytest's cache directory.

A committed store of thousands of entries is mostly unchanged from one run
to the next, and parsing its YAML takes seconds even with libyaml. So the
parse is kept under ``.pytest_cache`` (``config.cache``), keyed by the
SHA-256 of the file's bytes: every run still reads and hashes the whole file
(milliseconds per megabyte) and takes the kept parse only if the hash, the
parser that made it and the kept bytes' own checksum all match. A stat alone
is never trusted: a checkout or an editor can keep a size and a modification
time. Anything else (another hash, a torn or foreign cache file, a cache
directory that cannot be read or written) is a miss, and a miss is what a
run without the cache does: parse the file.

The parse is kept pickled, for speed, and read back by an unpickler that
refuses every global, so what a cache file can make is plain data
(mappings, lists, strings, numbers, booleans, None) and never runs code; a
parse holding anything else (a YAML timestamp, which loads as a datetime) is
not kept, and that file is parsed on every run.

One cache file per store file, replaced atomically, so concurrent processes
(xdist workers, parallel jobs on one checkout) each read a whole file,
theirs or another's, and check it; the cache holds one parse per store file.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import pickle
import tempfile
from collections.abc import Callable
from functools import cached_property
from pathlib import Path
from typing import Any

import pytest_cpsprop.plainyaml as plainyaml

#: the first bytes of a cache file; a new layout gets a new number
MAGIC = b"cpsprop-parse-1\n"
_CHECKSUM = 32   # bytes of the SHA-256 of the pickled part that follows MAGIC
#: the types a kept parse may hold (what the unpickler builds without a global;
#: the tuple is the cache file's own envelope, YAML's safe loader makes none)
_PLAIN = (dict, list, tuple, str, int, float, bool, type(None))


class Miss(Exception):
    """No usable kept parse (the caller parses the file)."""


def digest(raw: bytes) -> str:
    """The key of a store file's content."""
    return hashlib.sha256(raw).hexdigest()


class ParseCache:
    """Kept parses of store files, in a directory made on first use.

    ``directory`` is called once, when a file is first looked up (pytest's
    ``config.cache.mkdir``), so a session without a store file makes no
    directory.
    """

    def __init__(self, directory: Callable[[], Path]) -> None:
        self._directory = directory
        self._root: Path | None = None

    @cached_property
    def parser(self) -> str:
        """The YAML parser whose output is kept (asked once: it imports PyYAML)."""
        return plainyaml.parser()

    def get(self, path: Path, key: str) -> Any:
        """The kept parse of ``path`` whose bytes hash to ``key``; raises :class:`Miss`."""
        try:
            blob = self._file(path).read_bytes()
        except OSError:
            raise Miss from None
        payload = blob[len(MAGIC) + _CHECKSUM:]
        if not blob.startswith(MAGIC) or \
                blob[len(MAGIC):len(MAGIC) + _CHECKSUM] != hashlib.sha256(payload).digest():
            raise Miss
        try:
            kept = _PlainUnpickler(io.BytesIO(payload)).load()
        except Exception:   # a checksummed file should load; if it does not, parse
            raise Miss from None
        if not (isinstance(kept, tuple) and len(kept) == 3
                and kept[0] == self.parser and kept[1] == key):
            raise Miss
        return kept[2]

    def put(self, path: Path, key: str, data: Any) -> None:
        """Keep ``data`` as the parse of ``path``'s bytes hashing to ``key``.

        Best effort: a parse that is not plain data, or a cache directory
        that cannot be written, keeps nothing (the next run parses again).
        """
        buffer = io.BytesIO()
        try:
            _PlainPickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(
                (self.parser, key, data))
            target = self._file(path)
        except (_NotPlain, OSError, RecursionError):
            return
        payload = buffer.getvalue()
        with contextlib.suppress(OSError):
            _replace(target, MAGIC + hashlib.sha256(payload).digest() + payload)

    def _file(self, path: Path) -> Path:
        if self._root is None:
            self._root = Path(self._directory())
        name = hashlib.sha1(str(path.resolve()).encode()).hexdigest()[:20]
        return self._root / f"{name}.pickle"


class _NotPlain(Exception):
    """A parse holding something other than plain data: not kept."""


class _PlainPickler(pickle.Pickler):
    def reducer_override(self, obj: Any) -> Any:
        # called for what needs a reduction (the plain types mostly do not);
        # anything not plain would need a global to load: refuse to keep it
        if type(obj) in _PLAIN:
            return NotImplemented
        raise _NotPlain(type(obj).__name__)


class _PlainUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        raise pickle.UnpicklingError(f"a kept parse names {module}.{name}: not plain data")


def _replace(target: Path, blob: bytes) -> None:
    """Write ``blob`` to ``target`` atomically (a reader sees the old file or this)."""
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=target.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(blob)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
