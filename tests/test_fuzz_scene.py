"""Thousands of mutated report documents: the reader answers with a report or an InputError."""

import copy
import json

import numpy as np

from reclaim.errors import InputError
from reclaim.scene import SceneReport
from tests.helpers import random_report

VALUES = [None, 0, -1, 1.5, 1e308, "x", "", [], {}, [1, 2], [[1, 2, 3]], {"size": [2, 2], "counts": "0"},
          {"size": [-1, 2], "counts": [1]}, True, "NaN", [None, None]]


def _mutate(doc, rng):
    """Replace, delete or add one value somewhere in a JSON tree."""
    path = []
    node = doc
    while isinstance(node, (dict, list)) and node and rng.random() < 0.8:
        key = rng.choice(list(node.keys())) if isinstance(node, dict) else int(rng.integers(len(node)))
        path.append((node, key))
        node = node[key]
    if not path:
        return copy.deepcopy(VALUES[int(rng.integers(len(VALUES)))])
    parent, key = path[-1]
    r = rng.random()
    if r < 0.3 and isinstance(parent, dict):
        del parent[key]
    elif r < 0.4 and isinstance(parent, dict):
        parent["extra_" + str(int(rng.integers(9)))] = 1
    else:
        parent[key] = copy.deepcopy(VALUES[int(rng.integers(len(VALUES)))])
    return doc


def test_fuzz_report_reader():
    rng = np.random.default_rng(20261214)
    base = [random_report(np.random.default_rng(s)).to_json() for s in range(8)]
    ok = bad = 0
    for i in range(3000):
        text = base[i % len(base)]
        if rng.random() < 0.15:
            cut = int(rng.integers(len(text)))
            text = text[:cut]
        else:
            doc = json.loads(text)
            for _ in range(int(rng.integers(1, 4))):
                doc = _mutate(doc, rng)
            text = json.dumps(doc)
        try:
            SceneReport.from_json(text)
            ok += 1
        except InputError:
            bad += 1
    assert ok > 50 and bad > 500
