"""A float-tolerant diff of two USD layers (for golden baselines, as OpenUSD's testenv does).

Compares layer metadata, the prim and property specs, every field of each spec, and every time
sample, with arrays of floats compared within ``atol``. Returns readable differences; an empty
list means the layers match. :func:`assert_matches_baseline` is the golden-baseline check.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf

#: Set (to anything) to rewrite the golden baselines that no longer match.
UPDATE_BASELINES = "SKINTOUCH_UPDATE_BASELINES"

IGNORED_LAYER_FIELDS = {"documentation", "comment"}


def _close(a: object, b: object, atol: float) -> bool:
    if type(a) is not type(b):
        return False
    try:
        x, y = np.asarray(a), np.asarray(b)
    except Exception:  # not array-like: compare as values
        return a == b
    if x.dtype.kind in "fc" and y.dtype.kind in "fc":
        return x.shape == y.shape and bool(np.allclose(x, y, atol=atol, rtol=0))
    return a == b


def _fields(spec: Sdf.Spec) -> dict[str, object]:
    return {key: spec.GetInfo(key) for key in spec.ListInfoKeys() if key not in ("timeSamples",)}


def diff_layers(actual: Sdf.Layer, expected: Sdf.Layer, atol: float = 1e-5) -> list[str]:
    """Differences between ``actual`` and ``expected`` (empty when they match)."""
    problems: list[str] = []
    a_root, e_root = _fields(actual.pseudoRoot), _fields(expected.pseudoRoot)
    for key in sorted(set(a_root) | set(e_root) - IGNORED_LAYER_FIELDS):
        if key in IGNORED_LAYER_FIELDS:
            continue
        if not _close(a_root.get(key), e_root.get(key), atol):
            problems.append(f"layer {key}: {a_root.get(key)!r} != {e_root.get(key)!r}")

    def paths(layer: Sdf.Layer) -> set[Sdf.Path]:
        found: set[Sdf.Path] = set()
        layer.Traverse(Sdf.Path.absoluteRootPath, found.add)
        found.discard(Sdf.Path.absoluteRootPath)
        return found

    a_paths, e_paths = paths(actual), paths(expected)
    for path in sorted(a_paths ^ e_paths):
        where = "only in actual" if path in a_paths else "only in expected"
        problems.append(f"{path}: {where}")
    for path in sorted(a_paths & e_paths):
        a_spec, e_spec = actual.GetObjectAtPath(path), expected.GetObjectAtPath(path)
        a_fields, e_fields = _fields(a_spec), _fields(e_spec)
        for key in sorted(set(a_fields) | set(e_fields)):
            if not _close(a_fields.get(key), e_fields.get(key), atol):
                problems.append(f"{path} {key}: {a_fields.get(key)!r} != {e_fields.get(key)!r}")
        if path.IsPropertyPath():
            a_times = actual.ListTimeSamplesForPath(path)
            e_times = expected.ListTimeSamplesForPath(path)
            if list(a_times) != list(e_times):
                problems.append(f"{path}: time samples {list(a_times)} != {list(e_times)}")
                continue
            for t in a_times:
                a_value = actual.QueryTimeSample(path, t)
                e_value = expected.QueryTimeSample(path, t)
                if not _close(a_value, e_value, atol):
                    problems.append(f"{path} @ {t}: values differ beyond {atol}")
    return problems


def assert_matches_baseline(actual: Path, baseline: Path, atol: float = 1e-5) -> None:
    """The layer file ``actual`` matches the golden ``baseline`` within ``atol``.

    With ``SKINTOUCH_UPDATE_BASELINES`` set, a baseline that differs (or is missing) is
    rewritten from ``actual`` and the test fails, naming the file, so that no run passes
    until the new baseline has been reviewed and the suite run again without it; a baseline
    that matches is left alone, and the test passes."""
    if baseline.exists():
        expected = Sdf.Layer.FindOrOpen(str(baseline))
        expected.Reload()  # the registry may hold a copy read before the file changed
        problems = diff_layers(Sdf.Layer.FindOrOpen(str(actual)), expected, atol)
    else:
        problems = [f"{baseline}: no such baseline"]
    if problems and os.environ.get(UPDATE_BASELINES):
        shutil.copyfile(actual, baseline)
        pytest.fail(
            f"rewrote {baseline}: review the diff and run again without {UPDATE_BASELINES}\n"
            + "\n".join(problems[:20]),
            pytrace=False,
        )
    assert problems == [], "\n".join(problems[:20])
