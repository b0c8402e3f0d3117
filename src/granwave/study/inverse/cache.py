"""The fit's disk cache: the emulators (:mod:`granwave.study.inverse.emulator`) and the features of
measured traces, in one folder (:func:`cache_dir`).

Features. Reading a traces file and finding its strikes' waves takes ~0.2-0.7 s (the reader, the
pre-processing, the detection's compiled kernels); the result depends only on the file's bytes,
the ``[data]`` options that read and analyse it (``time_unit``, ``channel``, ``sensitivity``,
``low_pass``, ``k_sigma``), the sensor kind of the run and granwave's version. ``features-KEY.json``
keeps the strikes' features and the notes of the analysis, KEY a hash of all of these
(:func:`features_key`), so a second fit of the same file reads them back in ~1 ms; an edited file
has another KEY. A read that warned is not kept (its warnings are said again the next time).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from pathlib import Path

from granwave._version import __version__

#: the version of a features file's layout
FEATURES_FORMAT = 1
#: the ``[data]`` options that change what is read from a traces file
READ_OPTIONS = ("time_unit", "channel", "sensitivity", "low_pass", "k_sigma")


def cache_dir() -> Path:
    """Where emulators and trace features are kept: ``$GRANWAVE_CACHE_DIR/emulators``, by default
    ``$XDG_CACHE_HOME/granwave/emulators`` (``~/.cache`` without the variable)."""
    root = os.environ.get("GRANWAVE_CACHE_DIR")
    if not root:
        root = str(Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "granwave")
    return Path(root) / "emulators"


def features_key(path: Path, options: Mapping, sensor_kind: str) -> str:
    """The hash naming the features of the traces file ``path`` read with ``options`` (a
    ``[data]`` table) for a run of ``sensor_kind``: of its bytes, the read options, the kind and
    the version."""
    h = hashlib.sha256()
    h.update(json.dumps({"format": FEATURES_FORMAT, "granwave": __version__, "sensor_kind": sensor_kind,
                         "options": {k: options.get(k) for k in READ_OPTIONS}},
                        sort_keys=True, default=str).encode("utf-8"))
    h.update(Path(path).read_bytes())
    return h.hexdigest()[:24]


def _features_file(folder: str | Path, key: str) -> Path:
    return Path(folder) / f"features-{key}.json"


def read_features(folder: str | Path, key: str) -> tuple[list[dict], list[str]] | None:
    """The strikes' features and the notes kept under ``key``; None where there are none (or the
    file is damaged or of another format: it is read again)."""
    try:
        d = json.loads(_features_file(folder, key).read_text("utf-8"))
        if d.get("format") != FEATURES_FORMAT or d.get("key") != key:
            return None
        return [dict(r) for r in d["strikes"]], [str(n) for n in d["notes"]]
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def keep_features(folder: str | Path, key: str, strikes: list[dict], notes: list[str]) -> None:
    """Write the features under ``key`` (aside, then moved into place); a folder that cannot be
    written is passed over (the next fit reads the traces again)."""
    path = _features_file(folder, key)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps({"format": FEATURES_FORMAT, "key": key, "strikes": strikes, "notes": notes}),
                       encoding="utf-8")
        os.replace(tmp, path)
    except OSError:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass


__all__ = ["FEATURES_FORMAT", "READ_OPTIONS", "cache_dir", "features_key", "keep_features", "read_features"]
