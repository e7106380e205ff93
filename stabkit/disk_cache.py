"""A small on-disk JSON cache for values derived with sympy (the report's MathML, the Jury terms).

Deriving and printing the report's formulas with sympy takes seconds in
every process, for a text that only depends on a few integers and on the
code; the Jury conditions of :mod:`stabkit.analysis.stability` are integer
polynomials whose derivation (and sympy's import) cost most of a second.
The cache keeps such values in one JSON file per key under the user's cache
directory: ``$STABKIT_CACHE_DIR``, else ``$XDG_CACHE_HOME/stabkit``,
else ``~/.cache/stabkit`` (``STABKIT_CACHE_DIR=""`` turns the cache off).

The key holds the stabkit and sympy versions and a hash of the source files
the value is computed from, so an edited derivation is never served stale.
Any problem with the cache (a directory that cannot be created or written, a
truncated, corrupt or foreign file) falls back to computing the value; a file
is written to a temporary name and renamed, so a reader never sees half of one.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Iterable

__all__ = ["cache_dir", "cache_key", "cached_json"]

_FORMAT = 1  # bump when the file layout changes


def cache_dir() -> Path | None:
    """The cache directory (not created here), or None when ``STABKIT_CACHE_DIR`` is set to ``""``.

    Returns
    -------
    Path or None
    """
    env = os.environ.get("STABKIT_CACHE_DIR")
    if env is not None:
        return Path(env) if env else None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "stabkit"


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "none"


def cache_key(name: str, params: Any, sources: Iterable[str | Path]) -> str:
    """The hex key of a cached value.

    Parameters
    ----------
    name : str
        What is cached (also the file name's prefix).
    params : JSON-serialisable
        The arguments the value depends on.
    sources : iterable of paths
        Source files the value is computed from (their bytes enter the key).

    Returns
    -------
    str
    """
    from . import __version__

    h = hashlib.sha256()
    h.update(json.dumps([_FORMAT, name, __version__, _version("sympy"), params], sort_keys=True).encode())
    for src in sources:
        h.update(Path(src).read_bytes())
    return h.hexdigest()[:32]


def _read(path: Path, key: str) -> Any:
    """The value stored at ``path`` under ``key``; KeyError if absent, corrupt or of another key."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        raise KeyError(key) from None
    if not isinstance(doc, dict) or doc.get("key") != key or "value" not in doc:
        raise KeyError(key)
    return doc["value"]


def _write(path: Path, key: str, value: Any) -> None:
    """Store ``value`` atomically (temporary file, then rename); silently nothing if that fails."""
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump({"key": key, "value": value}, f)
        os.replace(tmp, path)
        tmp = None
    except OSError:
        pass  # read-only or full cache: the value was computed, the next run computes it again
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def cached_json(name: str, params: Any, sources: Iterable[str | Path], compute: Callable[[], Any],
                validate: Callable[[Any], bool] = lambda v: True) -> Any:
    """``compute()``'s JSON value, from the cache when a valid entry for the key is there.

    Parameters
    ----------
    name : str
        What is cached.
    params : JSON-serialisable
        The arguments ``compute`` depends on.
    sources : iterable of paths
        Source files whose content decides the value (see :func:`cache_key`).
    compute : callable
        Computes the value (JSON-serialisable) on a miss.
    validate : callable
        Says whether a value read from the cache has the expected shape; if not, it is recomputed.

    Returns
    -------
    JSON value
    """
    where = cache_dir()
    if where is None:
        return compute()
    key = cache_key(name, params, sources)
    path = where / f"{name}-{key}.json"
    try:
        value = _read(path, key)
        if validate(value):
            return value
    except KeyError:
        pass
    value = compute()
    _write(path, key, value)
    return value
