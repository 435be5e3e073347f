"""The counterexample store: every bug found, kept for regression replay.

One YAML file per test under ``.cpsprop/store/`` (ini ``cps_store``), meant to
be reviewed and committed like a snapshot. Each entry holds the property, the
configuration, how it failed and what its replay said last. Entries are never
deleted by the plugin: one that stops failing is marked ``fixed`` and keeps
being replayed, so a regression shows up as ``regressed``.

Writes are atomic (temporary file in the same directory, then ``os.replace``)
and read-modify-write cycles hold an advisory lock, so two processes (xdist
workers, parallel CI jobs) adding entries at once both keep theirs. A file
that does not parse as a store is reported by name and left untouched; its
valid entries are still replayed, and what a run finds goes to a side file
next to it, merged back (and only then removed) once the file is readable.

A store can hold thousands of entries, so a :class:`Store` keeps what it read
for the session (one parse per file, checked against the file's identity and
modification time before each use, so another process's write is seen), and
given a :class:`~pytest_cpsprop.parsecache.ParseCache` (the plugin gives it
pytest's cache directory) it parses a file only when its bytes are new to
the cache, not once per session.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import os
import re
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest_cpsprop.plainyaml as plainyaml

from .outcomes import EntryKind, EntryStatus

try:
    import fcntl
except ImportError:  # pragma: no cover (Windows: atomic replace still keeps files whole)
    fcntl = None  # type: ignore[assignment]
from .parsecache import Miss, ParseCache, digest
from .results import plain

VERSION = 1
#: seconds a run waits for another process's store lock before it gives up
LOCK_TIMEOUT = 60.0
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")


@dataclass
class LoadResult:
    entries: list[dict[str, Any]]
    problems: list[str]
    #: the learned transference margin of each property (``transference.Margin``)
    margins: dict[str, Any] = field(default_factory=dict)
    #: what was done that is not a problem (side files merged), for the summary
    notes: list[str] = field(default_factory=list)


@dataclass
class _Read:
    """A file as read: its identity then, what it held, what was wrong with it."""

    stamp: tuple[int, ...]
    data: dict[str, Any]
    problems: list[str]

    @property
    def whole(self) -> bool:
        """Readable, and every entry a store entry: safe to rewrite."""
        return not self.problems and not _bad_entries(self.data)


def file_name(nodeid: str) -> str:
    """A file name for a test id that cannot leave the store directory."""
    stem = _UNSAFE.sub("_", nodeid).strip("._")[:80] or "test"
    tag = hashlib.sha1(nodeid.encode()).hexdigest()[:10]
    return f"{stem}-{tag}.yaml"


def entry_key(prop: str, config: Mapping[str, Any]) -> str:
    text = prop + "|" + repr(sorted((k, repr(v)) for k, v in config.items()))
    return hashlib.sha1(text.encode()).hexdigest()[:12]


class Store:
    """The store directory of one run (one per session: it caches what it read)."""

    def __init__(self, root: Path, lock_timeout: float = LOCK_TIMEOUT,
                 parses: ParseCache | None = None) -> None:
        self.root = Path(root)
        self.lock_timeout = lock_timeout
        #: parses kept across sessions (None: every session parses its files)
        self.parses = parses
        self._cache: dict[Path, _Read] = {}
        #: the files this Store rewrote: what a user has to review and commit
        self.written: set[Path] = set()

    def path_for(self, nodeid: str) -> Path:
        path = (self.root / file_name(nodeid)).resolve()
        if path.parent != self.root.resolve():  # defence in depth; file_name is safe
            raise ValueError(f"store path for {nodeid!r} escapes {self.root}")
        return path

    # -- reading --------------------------------------------------------------
    def load(self, nodeid: str, prop: str | None = None) -> LoadResult:
        """Entries of ``nodeid`` (for ``prop`` if given), and problems found.

        Side files (what was found while the main file was unreadable) are
        merged into a main file that is readable again, once; until then they
        are read along with it, an entry in both counting once.
        """
        main = self.path_for(nodeid)
        notes: list[str] = []
        if _side_files(main):
            try:
                with _locked(self.root, self.lock_timeout):
                    data = self._writable(main)
                    if data is not None:
                        _, notes = self._merge_sides(main, data, nodeid)
            except OSError as exc:  # a read-only store: read both, as before
                notes = [f"store: the side files of {main} could not be merged into it "
                         f"({type(exc).__name__}: {exc}); both are read"]
        entries: list[dict[str, Any]] = []
        problems: list[str] = []
        margins: dict[str, Any] = {}
        seen: set[str] = set()
        for path in (main, *_side_files(main)):
            if not path.exists():
                continue
            read = self._read(path)
            problems.extend(read.problems)
            stored = read.data.get("transference")
            if isinstance(stored, dict):
                margins = {**stored, **margins}   # the main file's margin first
            for i, entry in enumerate(read.data.get("entries", [])):
                bad = _entry_problem(entry)
                if bad:
                    problems.append(f"{path}: entry {i + 1} ignored: {bad}")
                    continue
                if entry["key"] in seen:
                    continue
                seen.add(entry["key"])
                if prop is None or entry["property"] == prop:
                    entries.append(entry)
        return LoadResult(entries, problems, margins, notes)

    def _read(self, path: Path) -> _Read:
        """``path`` as read, from the cache if the file is still the one read."""
        try:   # stat before reading: a file replaced in between is only read again
            st = path.stat()
        except OSError:
            stamp: tuple[int, ...] = ()
        else:
            stamp = (st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)
        cached = self._cache.get(path)
        if cached is not None and stamp and cached.stamp == stamp:
            return cached
        data, problems = _read(path, self.parses)
        read = _Read(stamp, data, problems)
        if stamp:
            self._cache[path] = read
        return read

    def _write(self, path: Path, doc: dict[str, Any]) -> None:
        raw = _atomic_write(path, doc)
        self.written.add(path)
        st = path.stat()
        data = plain(doc)   # what the text written parses to (tests/test_store_cache.py)
        self._cache[path] = _Read((st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns),
                                  data, [])
        if self.parses is not None:   # the next session finds the new file parsed
            self.parses.put(path, digest(raw), data)

    # -- writing --------------------------------------------------------------
    def record(self, nodeid: str, entries: list[dict[str, Any]],
               margins: dict[str, Any] | None = None) -> tuple[Path, list[str]]:
        """Add or update ``entries`` (matched by key) and the learned
        ``margins`` (by property); returns the file written and the problems
        seen.

        A file that cannot be read as a store is never overwritten: the new
        entries go to a side file next to it (read back by :meth:`load`), so
        nothing is lost either way. A file is rewritten only when it changes.
        """
        if not entries and not margins:
            return self.path_for(nodeid), []
        self.root.mkdir(parents=True, exist_ok=True)
        path = self.path_for(nodeid)
        with _locked(self.root, self.lock_timeout):
            _remove_stale_temporaries(self.root)
            path, data, problems = self._target(path, nodeid)
            current = {e["key"]: e for e in data.get("entries", [])}
            order = list(current)
            for e in entries:
                if e["key"] in current:
                    merged = {**current[e["key"]], **e}
                    if "kind" in e and "reason" not in e:
                        merged.pop("reason", None)   # a provisional entry's, now settled
                    merged["found"] = current[e["key"]].get("found", e.get("found"))
                    current[e["key"]] = merged
                else:
                    current[e["key"]] = e
                    order.append(e["key"])
            doc: dict[str, Any] = {"version": VERSION, "nodeid": nodeid,
                                   "entries": [current[k] for k in order]}
            kept = data.get("transference")
            learned = {**(kept if isinstance(kept, dict) else {}), **(margins or {})}
            if learned:
                doc["transference"] = plain(learned)
            if plain(doc) != data:   # a committed store changes only when there is news
                self._write(path, doc)
        return path, problems

    def _writable(self, main: Path) -> dict[str, Any] | None:
        """What ``main`` holds if it may be rewritten (missing, or whole), else None."""
        if not main.exists():
            return {}
        read = self._read(main)
        return read.data if read.whole else None

    def _target(self, main: Path, nodeid: str) -> tuple[Path, dict[str, Any], list[str]]:
        """The file to write ``main``'s entries to, what it holds, and the
        problems (and what was merged); called under the lock.

        ``main`` itself when it is missing or whole; its side files are then
        merged into it first. Otherwise it is left byte for byte as it is, and
        the first side file that is missing or whole takes the entries; one
        that is not is skipped in turn.
        """
        data = self._writable(main)
        if data is not None:
            return main, *self._merge_sides(main, data, nodeid)
        read = self._read(main)
        problems = list(read.problems) or [
            f"{main}: entries {_bad_entries(read.data)} are not store entries; left in "
            f"place, byte for byte: what this run found goes to a side file next to it"]
        for n in range(1, 100):
            path = _recovered(main, n)
            if not path.exists():
                return path, {}, problems
            side = self._read(path)
            if side.whole:
                return path, side.data, problems
            # an unreadable file's own message already says it is left in place
            problems.extend(side.problems or [
                f"{path}: entries {_bad_entries(side.data)} are not store entries; left "
                f"in place, byte for byte"])
        raise OSError(f"{main}: 99 side files and none writable; clean the store up")

    def _merge_sides(self, main: Path, data: dict[str, Any], nodeid: str
                     ) -> tuple[dict[str, Any], list[str]]:
        """Merge the whole side files of ``main`` (readable, or missing) into it.

        Each side entry is taken whole; a key ``main`` already holds keeps
        ``main``'s copy, since that is the file the user repaired and reviewed
        (a status the side copy had is found again by the next replay). A
        side file is removed only once the merged file is on disk; one that
        cannot be read is left in place and named.
        """
        sides = _side_files(main)
        if not sides:
            return data, []
        entries = list(data.get("entries", []))
        keys = {e["key"] for e in entries}
        margins = dict(data.get("transference") or {})
        merged: list[tuple[Path, int, int]] = []
        notes: list[str] = []
        for side in sides:
            read = self._read(side)
            if not read.whole:   # its own problem is warned when it is read
                notes.append(f"store: side file {side} not merged into {main.name}, as "
                             f"it is not wholly readable; left in place, byte for byte")
                continue
            fresh = [e for e in read.data.get("entries", []) if e["key"] not in keys]
            keys.update(e["key"] for e in fresh)
            entries.extend(fresh)
            stored = read.data.get("transference")
            margins = {**(stored if isinstance(stored, dict) else {}), **margins}
            merged.append((side, len(fresh), len(read.data.get("entries", [])) - len(fresh)))
        if not merged:
            return data, notes
        doc: dict[str, Any] = {"version": VERSION, "nodeid": nodeid, "entries": entries}
        if margins:
            doc["transference"] = margins
        self._write(main, doc)
        _sync_directory(main.parent)   # the rename is durable before a side file goes
        for side, taken, known in merged:
            side.unlink()
            self._cache.pop(side, None)
            kept = f" ({known} already there by key: kept {main.name}'s copy)" if known else ""
            notes.append(f"store: merged {_count(taken, 'entry', 'entries')} of side file "
                         f"{side.name} into {main}{kept}; side file removed")
        return self._cache[main].data, notes


def _count(n: int, one: str, many: str) -> str:
    return f"{n} {one if n == 1 else many}"


def _recovered(path: Path, n: int = 1) -> Path:
    suffix = "" if n == 1 else f"-{n}"
    return path.with_name(f"{path.stem}.recovered{suffix}.yaml")


def _side_files(main: Path) -> list[Path]:
    """The side files of ``main`` that exist, oldest name first."""
    found = []
    n = 1
    while _recovered(main, n).exists() or n == 1:
        if _recovered(main, n).exists():
            found.append(_recovered(main, n))
        n += 1
    return found


def new_entry(prop: str, config: Mapping[str, Any], kind: EntryKind | str, *,
              surrogate: float | None = None, full: str | None = None,
              full_robustness: float | None = None, reason: str = "") -> dict[str, Any]:
    """A store entry for a newly found counterexample, as plain values."""
    stamp = now()
    entry: dict[str, Any] = {
        "key": entry_key(prop, config),
        "property": prop,
        "kind": EntryKind(kind).value,
        "status": EntryStatus.FAILING.value,
        "config": plain(dict(config)),
        "surrogate_robustness": _num(surrogate),
        "full_verdict": None if full is None else str(full),
        "full_robustness": _num(full_robustness),
        "found": stamp,
    }
    if reason:
        entry["reason"] = reason
    return entry


def now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()


def _num(v: float | None) -> float | None:
    return None if v is None else float(v)


def _read(path: Path, parses: ParseCache | None = None) -> tuple[dict[str, Any], list[str]]:
    import yaml

    try:
        data = _parsed(path.read_bytes(), path, parses)
    except (OSError, UnicodeDecodeError, yaml.YAMLError, plainyaml.AliasError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        return {}, [f"{path}: not a readable store file ({first}); left in place"]
    if not isinstance(data, dict):
        return {}, [f"{path}: not a store file (top level is {type(data).__name__}); "
                    f"left in place"]
    version = data.get("version")
    if version != VERSION:
        return {}, [f"{path}: store format version {version!r} is not supported by this "
                    f"pytest-cpsprop (expects {VERSION}); left in place, not replayed"]
    if not isinstance(data.get("entries", []), list):
        return {}, [f"{path}: 'entries' is not a list; left in place"]
    return data, []


def _parsed(raw: bytes, path: Path, parses: ParseCache | None) -> Any:
    """``raw`` (the bytes of ``path``) parsed, or the parse kept for the same bytes."""
    if parses is None:
        return _load(raw)
    key = digest(raw)
    try:
        return parses.get(path, key)
    except Miss:
        data = _load(raw)
    parses.put(path, key, data)
    return data


def _load(raw: bytes) -> Any:
    """A store file's bytes parsed, decoded as ``read_text`` would decode
    them (universal newlines)."""
    return plainyaml.load(raw.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n"))


def _bad_entries(data: dict[str, Any]) -> list[int]:
    """Positions (from 1) of the entries of ``data`` that are not store entries."""
    return [i + 1 for i, e in enumerate(data.get("entries", [])) if _entry_problem(e)]


def _entry_problem(entry: Any) -> str:
    if not isinstance(entry, dict):
        return "not a mapping"
    for key, kind in (("key", str), ("property", str), ("config", dict)):
        if not isinstance(entry.get(key), kind):
            return f"{key!r} missing or not a {kind.__name__}"
    return ""


def _atomic_write(path: Path, doc: dict[str, Any]) -> bytes:
    """Write ``doc`` to ``path`` atomically; returns the bytes written."""
    raw = ("# pytest-cpsprop counterexample store: review and commit it.\n" +
           plainyaml.dump(doc)).encode("utf-8")
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would hide the store from a CI group
        with os.fdopen(fd, "wb") as fh:   # bytes: the ones the parse cache is keyed by
            fh.write(raw)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return raw


def _sync_directory(directory: Path) -> None:
    """Flush a directory's entries (a rename) to disk, where the OS allows it."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # pragma: no cover (Windows cannot open a directory)
        return
    try:
        with contextlib.suppress(OSError):
            os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def _locked(directory: Path, timeout: float = LOCK_TIMEOUT) -> Iterator[None]:
    """An exclusive advisory lock on the store directory itself, waited for at
    most ``timeout`` seconds (saying so on stderr while it waits).

    Locking the directory, not a file in it, leaves nothing behind for users
    who commit their store. Where flock is unavailable (Windows), atomic
    replace still keeps every file whole.
    """
    if fcntl is None:  # pragma: no cover
        yield
        return
    fd = os.open(directory, os.O_RDONLY)
    try:
        deadline = time.monotonic() + timeout
        said = False
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    raise OSError(f"the store lock on {directory} was held by another "
                                  f"process for more than {timeout:g} s "
                                  f"(--cps-lock-timeout)") from None
                if not said:
                    print(f"cpsprop: waiting for the store lock on {directory}, held by "
                          f"another pytest-cpsprop process (at most {timeout:g} s)",
                          file=sys.stderr, flush=True)
                    said = True
                time.sleep(0.05)
        yield
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def _remove_stale_temporaries(root: Path) -> None:
    """Temporary files of writes that never finished (a killed run).

    Called under the store lock: every writer holds it while its temporary
    file exists, so any temporary file seen here is a dead writer's.
    """
    for tmp in root.glob("*.yaml*.tmp"):
        with contextlib.suppress(OSError):
            tmp.unlink()
