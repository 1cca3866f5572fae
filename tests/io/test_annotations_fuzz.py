"""Fuzzing the annotation readers: thousands of mutated COCO, VIA and Label Studio documents.

Each document is a valid one (written by reclaim, or hand-written as other tools write them)
with one to three random mutations: keys deleted, values replaced by values of other types
or out-of-range numbers (NaN, inf, 2**70, negative sizes), list items duplicated or dropped,
nodes swapped, or the JSON text truncated or with a byte changed. A reader may succeed or
raise InputError; anything else (KeyError, TypeError, a crash in pycocotools) is a bug.
"""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from pycocotools import mask as cocomask

from reclaim.errors import InputError
from reclaim.io.annotations import (
    coco_json,
    read_coco_json,
    read_label_studio_json,
    read_via_json,
    via_json,
)
from reclaim.scene import Component, Scene, Screw, Wire

INTERESTING = [None, True, False, 0, -1, 1, 3, 2**31, 2**63, 2**70, -2**70, 0.5, -0.5, 1e308,
               -1e308, float("nan"), float("inf"), float("-inf"), "", "abc", "0", "1.5", "T8",
               [], {}, [1, 2, 3], [[1, 2], [3, 4]], [1.5, 2.5, 3.5, 4.5, 5.5, 6.5], {"a": 1},
               {"size": [40, 60], "counts": "PQ"}, {"size": [40, 60], "counts": [2400]},
               "polygon", "circle", "rect", "point", "screw", "component", "wire", "a" * 300]


def _scene() -> Scene:
    rng = np.random.default_rng(2024)
    h, w = 40, 60
    m = np.zeros((h, w), bool)
    m[4:20, 5:30] = True
    m[8:12, 10:14] = False
    m2 = np.zeros((h, w), bool)
    m2[25:35, 40:55] = True
    return Scene(
        components=[Component.from_mask(m, id="component_0", label="pcb", score=0.9),
                    Component.from_mask(m2, id="component_1", label="magnet"),
                    Component(id="component_2", label="arm", bbox_xyxy=[1, 2, 10, 12],
                              center_xy=[5, 7], area_px=90)],
        screws=[Screw(id="screw_0", label="screw", head_type="T8", center_xy=(33.5, 8.25),
                      radius_px=3.5, score=0.7, world_xyz=rng.uniform(-1, 1, 3)),
                Screw(id="screw_1", label="artefact", center_xy=(50.0, 20.0), radius_px=2.0)],
        wires=[Wire(id="wire_0", label="wire", mask=m2 & (np.arange(w) % 3 == 0),
                    polylines=[np.array([[1.0, 38.0], [20.0, 36.5], [30.0, 39.0]])],
                    length_px=30.0, cut_points_xy=[[10.0, 37.0]])],
        image_size=(h, w), metadata={"file_name": "drive.png", "image_id": 1})


def _rle_text() -> str:
    m = np.zeros((20, 30), np.uint8, order="F")
    m[3:9, 4:20] = 1
    return cocomask.encode(m)["counts"].decode()


def _foreign_coco() -> dict:
    return {
        "images": [{"id": 1, "file_name": "a.jpg", "width": 60, "height": 40},
                   {"id": "b", "file_name": "b.jpg", "width": 30, "height": 20}],
        "categories": [{"id": 1, "name": "pcb"}, {"id": 2, "name": "PH2"},
                       {"id": 3, "name": "wire"}],
        "annotations": [
            {"id": 1, "image_id": 1, "category_id": 1, "bbox": [1, 1, 20, 10], "area": 200,
             "segmentation": [[1, 1, 21, 1, 21, 11, 1, 11], [30, 5, 40, 5, 35, 15]],
             "iscrowd": 0},
            {"id": 2, "image_id": 1, "category_id": 2, "bbox": [40, 20, 6, 6]},
            {"id": 3, "image_id": "b", "category_id": 3, "iscrowd": 1,
             "segmentation": {"size": [20, 30], "counts": [100, 50, 450]}},
            {"id": 4, "image_id": "b", "category_id": 1,
             "segmentation": {"size": [20, 30], "counts": _rle_text()}, "score": 0.5},
        ],
    }


def _foreign_via() -> dict:
    return {"img.jpg1000": {"filename": "img.jpg", "size": 1000, "file_attributes": {},
                            "regions": [
        {"shape_attributes": {"name": "polygon", "all_points_x": [2, 20, 18, 3],
                              "all_points_y": [2, 3, 15, 14]},
         "region_attributes": {"label": "pcb"}},
        {"shape_attributes": {"name": "rect", "x": 25, "y": 2, "width": 8, "height": 6},
         "region_attributes": {"label": "magnet"}},
        {"shape_attributes": {"name": "circle", "cx": 40, "cy": 10, "r": 3},
         "region_attributes": {"label": "torx8"}},
        {"shape_attributes": {"name": "ellipse", "cx": 30, "cy": 25, "rx": 6, "ry": 3,
                              "theta": 0.3}, "region_attributes": {"class": "bay"}},
        {"shape_attributes": {"name": "polyline", "all_points_x": [1, 10, 20],
                              "all_points_y": [30, 28, 33]}, "region_attributes": {}},
        {"shape_attributes": {"name": "point", "cx": 50, "cy": 30},
         "region_attributes": {"type": {"screw": True}}},
    ]}, "old.jpg5": {"filename": "old.jpg", "size": 5, "regions": {"0": {
        "shape_attributes": {"name": "polygon", "all_points_x": [1, 5, 3],
                             "all_points_y": [1, 1, 4]}, "region_attributes": {}}}}}


def _label_studio() -> list:
    res = {"original_width": 80, "original_height": 50}
    return [{"id": 7, "data": {"image": "/data/upload/x.png"}, "annotations": [{"result": [
        {**res, "type": "rectanglelabels",
         "value": {"x": 10, "y": 10, "width": 20, "height": 30, "rectanglelabels": ["pcb"]}},
        {**res, "type": "polygonlabels",
         "value": {"points": [[50, 10], [70, 10], [60, 40]], "polygonlabels": ["magnet"]}},
        {**res, "type": "ellipselabels",
         "value": {"x": 80, "y": 80, "radiusX": 3, "radiusY": 3, "ellipselabels": ["T8"]}},
        {**res, "type": "keypointlabels",
         "value": {"x": 5, "y": 5, "keypointlabels": ["screw"]}},
    ]}]}]


def _nodes(obj, out, depth=0):
    """Every (container, key) pair in a JSON tree."""
    if depth > 12:
        return out
    if isinstance(obj, dict):
        for k in list(obj):
            out.append((obj, k))
            _nodes(obj[k], out, depth + 1)
    elif isinstance(obj, list):
        for i in range(len(obj)):
            out.append((obj, i))
            _nodes(obj[i], out, depth + 1)
    return out


def _mutate(doc, rng: np.random.Generator):
    nodes = _nodes(doc, [])
    if not nodes:
        return INTERESTING[int(rng.integers(len(INTERESTING)))]
    container, key = nodes[int(rng.integers(len(nodes)))]
    op = int(rng.integers(6))
    if op == 0:  # delete
        del container[key]
    elif op == 1:  # replace by an interesting value
        container[key] = copy.deepcopy(INTERESTING[int(rng.integers(len(INTERESTING)))])
    elif op == 2:  # replace by another node's value (type confusion)
        other_c, other_k = nodes[int(rng.integers(len(nodes)))]
        container[key] = copy.deepcopy(other_c[other_k])
    elif op == 3:  # numbers nudged or negated
        v = container[key]
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            container[key] = [-v, v + 1, v * 1000, v - 0.5, 0][int(rng.integers(5))]
        else:
            container[key] = None
    elif op == 4:  # duplicate a list item / add a key
        if isinstance(container, list):
            container.insert(int(key), copy.deepcopy(container[key]))
        else:
            container[str(rng.choice(["kind", "id", "score", "label", "name", "size",
                                      "counts", "regions", "reclaim", "width"]))] = \
                copy.deepcopy(container[key])
    else:  # empty a container
        v = container[key]
        container[key] = type(v)() if isinstance(v, (list, dict)) else v
    return doc


def _fuzz(reader, bases, n, seed):
    rng = np.random.default_rng(seed)
    texts = [json.dumps(b) for b in bases]
    outcomes = {"ok": 0, "error": 0}
    for i in range(n):
        j = int(rng.integers(len(bases)))
        kind = rng.random()
        if kind < 0.12:  # broken text: truncated or a byte changed
            text = texts[j]
            if rng.random() < 0.5:
                data: object = text[: int(rng.integers(len(text)))]
            else:
                pos = int(rng.integers(len(text)))
                data = (text[:pos] + chr(int(rng.integers(32, 127))) + text[pos + 1:]).encode()
        else:
            doc = json.loads(texts[j])
            for _ in range(int(rng.integers(1, 4))):
                doc = _mutate(doc, rng)
            data = doc
        try:
            reader(data, name="fuzz.json")
            outcomes["ok"] += 1
        except InputError as exc:
            assert str(exc).startswith("fuzz.json"), exc
            outcomes["error"] += 1
        except Exception as exc:  # noqa: BLE001 - the point of the test
            shown = data if isinstance(data, (str, bytes)) else json.dumps(data)[:3000]
            pytest.fail(f"iteration {i} (seed {seed}): {type(exc).__name__}: {exc}\n{shown}")
    return outcomes


def test_fuzz_coco():
    bases = [coco_json([_scene()]), _foreign_coco()]
    out = _fuzz(read_coco_json, bases, 2000, seed=11)
    assert out["ok"] > 100 and out["error"] > 300, out  # both outcomes are exercised


def test_fuzz_via():
    bases = [via_json([_scene()], project=True), via_json([_scene()], project=False),
             _foreign_via()]
    out = _fuzz(read_via_json, bases, 2000, seed=12)
    assert out["ok"] > 100 and out["error"] > 300, out


def test_fuzz_label_studio():
    out = _fuzz(read_label_studio_json, [_label_studio()], 600, seed=13)
    assert out["ok"] > 30 and out["error"] > 30, out


def test_unmutated_bases_read():
    assert read_coco_json(coco_json([_scene()])).scenes["drive.png"] == _scene()
    assert len(read_coco_json(_foreign_coco()).scenes["b.jpg"].components) == 1
    via = read_via_json(_foreign_via())
    assert [len(s.components) for s in via.values()] == [3, 1]
    assert len(read_label_studio_json(_label_studio())["x.png"].screws) == 2
