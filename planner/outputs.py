"""The output writers: atomic files, JSON values, provenance.

Every machine-readable output carries the versions and the configuration it
was made with (see :func:`provenance`). Results render themselves
(``VerificationReport.summary`` / ``to_dict``, ``SteeringLimit.summary`` /
``to_dict``); this module only turns their values into files. It imports
only :mod:`planner.files` (the atomic writer), so any module may write
through it.
"""

from __future__ import annotations

import json
import math
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from .files import write_atomic

__all__ = ["PNG_PROVENANCE", "PNG_RUN_ID", "png_text", "provenance", "provenance_comment", "write_atomic",
           "write_json", "to_jsonable"]

#: PNG text-chunk keywords (tEXt/iTXt, read back with ``PIL.Image.open(f).text``)
PNG_PROVENANCE = "trailer-planner provenance"
PNG_RUN_ID = "trailer-planner run id"


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def provenance(*, run_id: str | None = None, **config: Any) -> dict:
    """Versions of this package and its numeric dependencies, plus ``config`` echoed.

    ``run_id`` (:func:`planner.files.new_run_id`), when given, is the
    ``"run_id"`` key: one id shared by every file of a run, so a mix of two
    runs' files (an interrupted publish) shows.

    Examples
    --------
    >>> p = provenance(run_id="0123abcd0123abcd", command="plan", seed=3)
    >>> p["run_id"], p["config"], sorted(p)
    ('0123abcd0123abcd', {'command': 'plan', 'seed': 3}, ['config', 'run_id', 'versions'])
    """
    versions = {
        name: _version(name)
        for name in ("trailer-planner", "numpy", "scipy", "shapely", "python-fcl", "ompl", "rerun-sdk",
                     "matplotlib", "ezdxf")
    }
    if versions["trailer-planner"] is None:
        # run from a checkout (not installed): the package still knows its own version
        from . import __version__

        versions["trailer-planner"] = __version__
    versions["python"] = platform.python_version()
    out = {"versions": versions, "config": to_jsonable(config)}
    if run_id is not None:
        out["run_id"] = str(run_id)
    return out


def _compact(prov: dict) -> str:
    return json.dumps(to_jsonable(prov), separators=(",", ":"), allow_nan=False)


def provenance_comment(prov: dict) -> str:
    """The ``# provenance: {...}`` line a text output (CSV) carries: the provenance, run id included, as JSON.

    Examples
    --------
    >>> provenance_comment({"versions": {}, "config": {}, "run_id": "ab12"})
    '# provenance: {"versions":{},"config":{},"run_id":"ab12"}\\n'
    """
    return "# provenance: " + _compact(prov) + "\n"


def png_text(prov: dict | None) -> dict[str, str]:
    """What a PNG's text chunks hold: ``Software``, the run id (:data:`PNG_RUN_ID`), the provenance JSON.

    The run id has a chunk of its own (as well as its place in the JSON) so a
    picture can be matched to its run's other files with any PNG reader.

    Examples
    --------
    >>> sorted(png_text({"versions": {}, "config": {}, "run_id": "ab12"}))
    ['Software', 'trailer-planner provenance', 'trailer-planner run id']
    >>> png_text({"versions": {}, "config": {}, "run_id": "ab12"})[PNG_RUN_ID]
    'ab12'
    """
    from . import __version__

    meta = {"Software": f"trailer-planner {__version__}"}
    if prov is not None:
        if prov.get("run_id") is not None:
            meta[PNG_RUN_ID] = str(prov["run_id"])
        meta[PNG_PROVENANCE] = _compact(prov)
    return meta


def to_jsonable(value: Any) -> Any:
    """Convert numpy values, tuples and non-finite floats into plain JSON values (inf/nan -> None).

    Parameters
    ----------
    value : object
        Nested dicts, lists, tuples, numpy arrays and scalars, paths.

    Returns
    -------
    object
        The same structure as plain ``dict``/``list``/``float``/``int``/``bool``/``str``.

    Examples
    --------
    >>> to_jsonable({"a": np.array([1.0, np.inf]), "b": (np.int64(2), np.bool_(True))})
    {'a': [1.0, None], 'b': [2, True]}
    """
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def write_json(path: str | Path, payload: Any) -> Path:
    """Write ``payload`` as indented JSON, atomically (:func:`write_atomic`).

    Parameters
    ----------
    path : str or Path
        The file to write.
    payload : object
        Anything :func:`to_jsonable` converts; non-finite numbers become ``null``.

    Returns
    -------
    Path
        ``path``.
    """
    return write_atomic(path, json.dumps(to_jsonable(payload), indent=2, allow_nan=False) + "\n")
