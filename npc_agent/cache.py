"""On-disk cache of compiled models and solved policies.

Compiling a scenario is quick, solving it is not, and every NPC, arena worker and
benchmark needs the same policy. Both are cached under one directory:

* ``$COMITY_CACHE`` when set, else ``.comity-cache/`` in the current directory
  (git-ignored, like ``out/``).

Entries are keyed by a sha256 of everything that determines them: the scenario's
``content_hash`` (its file text and ``--set`` overrides), the compile options
(``time_model``, ``intent``, ``dt``, ``max_phases``), for a policy the solver and its
limits, and :data:`CACHE_VERSION` (bumped when the compiler or the format changes).
Compiled models are pickles (``compiled-<key>.pkl``: the cache is the user's own);
policies are ``.npz`` files of alpha vectors and their actions
(``policy-<key>.npz``) with their solve report beside them in JSON. Writes go to a
temporary file then ``os.replace``, so parallel workers never see half a file.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from planner.core.policy import AlphaVectorPolicy

__all__ = ["CACHE_VERSION", "PolicyCache", "cache_dir", "cache_key"]

#: Part of every key: bump it when compiled models or policies change meaning (2: the typed
#: ``Compiled.states`` record replaced ``POMDP.meta``; planner modules moved).
CACHE_VERSION = 2


def cache_dir() -> Path:
    """The cache directory: ``$COMITY_CACHE`` or ``./.comity-cache`` (not created here)."""
    env = os.environ.get("COMITY_CACHE")
    return Path(env) if env else Path(".comity-cache")


def cache_key(kind: str, content_hash: str, options: Mapping[str, Any]) -> str:
    """A hex key for one cache entry.

    Args:
        kind: ``compiled`` or ``policy``.
        content_hash: the scenario's content hash.
        options: the options that determine the entry (JSON-serialisable).

    Returns:
        24 hex digits.
    """
    blob = json.dumps(
        {"v": CACHE_VERSION, "kind": kind, "scenario": content_hash, "options": dict(options)},
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


def _write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class PolicyCache:
    """Compiled models and policies on disk.

    Args:
        root: the directory (default :func:`cache_dir`); ``None`` entries are never
            read or written when ``enabled`` is false.
        enabled: whether to use the disk at all.
    """

    def __init__(self, root: str | os.PathLike[str] | None = None, *, enabled: bool = True) -> None:
        self.root = Path(root) if root is not None else cache_dir()
        self.enabled = enabled

    def _path(self, kind: str, key: str, ext: str) -> Path:
        return self.root / f"{kind}-{key}.{ext}"

    # ------------------------------------------------------------------ compiled models
    def load_compiled(self, key: str) -> Any | None:
        """The compiled model stored under ``key``, or ``None`` (also for an unreadable entry)."""
        if not self.enabled:
            return None
        p = self._path("compiled", key, "pkl")
        try:
            with p.open("rb") as f:
                return pickle.load(f)
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError):
            return None

    def store_compiled(self, key: str, compiled: Any) -> None:
        """Store a compiled model under ``key`` (no-op when disabled)."""
        if self.enabled:
            _write_atomic(self._path("compiled", key, "pkl"), pickle.dumps(compiled, protocol=pickle.HIGHEST_PROTOCOL))

    # ------------------------------------------------------------------ policies
    def load_policy(self, key: str) -> tuple[AlphaVectorPolicy, dict[str, Any]] | None:
        """The policy and its solve report stored under ``key``, or ``None``."""
        if not self.enabled:
            return None
        p = self._path("policy", key, "npz")
        try:
            with np.load(p, allow_pickle=False) as z:
                pol = AlphaVectorPolicy(z["alphas"], z["actions"], tuple(str(x) for x in z["names"]))
            report = json.loads(self._path("policy", key, "json").read_text())
        except (OSError, ValueError, KeyError):
            return None
        return pol, report

    def store_policy(self, key: str, policy: AlphaVectorPolicy, report: Mapping[str, Any]) -> None:
        """Store a policy and its report under ``key`` (no-op when disabled)."""
        if not self.enabled:
            return
        import io

        buf = io.BytesIO()
        np.savez(
            buf, alphas=policy.alphas, actions=policy.alpha_actions, names=np.array(policy.action_names, dtype=str)
        )
        _write_atomic(self._path("policy", key, "json"), json.dumps(dict(report), default=str).encode())
        _write_atomic(self._path("policy", key, "npz"), buf.getvalue())
