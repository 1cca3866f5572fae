import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reclaim.errors import InputError, ShapeError
from reclaim.scene import (
    SCHEMA,
    Camera,
    Change,
    Component,
    Entities,
    Gap,
    Observation,
    Rig,
    Scene,
    SceneReport,
    Screw,
    Transform,
    mask_to_rle,
    report_json_schema,
    rle_to_mask,
)
from tests.helpers import random_report, random_scene


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_report_json_round_trip_is_exact(seed):
    rep = random_report(np.random.default_rng(seed))
    text = rep.to_json()
    back = SceneReport.from_json(text)
    assert back == rep
    assert back.to_json() == text
    data = json.loads(text)
    assert data["schema"] == SCHEMA
    for key in ("components", "screws", "wires", "gaps", "predicates", "affordances", "changes",
                "config", "timings", "models"):
        assert key in data


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(1, 40), st.integers(0, 2**32 - 1))
def test_mask_rle_round_trip(h, w, seed):
    m = np.random.default_rng(seed).random((h, w)) < 0.3
    assert np.array_equal(rle_to_mask(mask_to_rle(m)), m)


def test_uncompressed_rle_is_read():
    m = np.zeros((3, 4), bool)
    m[1, 1:3] = True
    # column-major runs: 4 zeros, 1 one, 2 zeros, 1 one, 4 zeros
    assert np.array_equal(rle_to_mask({"size": [3, 4], "counts": [4, 1, 2, 1, 4]}), m)


def test_nan_becomes_null_and_back():
    s = Scene(components=[Component(id="c", height_m=float("nan"))])
    d = s.to_dict()
    assert d["components"][0]["height_m"] is None
    assert "NaN" not in s.to_json()


def test_entities_indexing_and_fields():
    screws = Entities([Screw(id=f"s{i}", score=i / 4, center_xy=(i, 2 * i), radius_px=i) for i in range(5)])
    assert screws[screws.score > 0.5].ids() == ["s3", "s4"]
    assert screws[[4, 0]].ids() == ["s4", "s0"]
    assert screws[1:3].ids() == ["s1", "s2"]
    assert screws["s2"].radius_px == 2
    assert screws.center_xy.shape == (5, 2)
    assert len(Entities.empty()) == 0 and Entities.empty().score.shape == (0,)
    assert Entities.merge([screws[:2], screws[3:]]).ids() == ["s0", "s1", "s3", "s4"]
    with pytest.raises(ShapeError, match="bool mask of length 5"):
        screws[np.array([True, False])]
    with pytest.raises(TypeError, match="one entity type"):
        Entities([Screw(), Gap()])
    with pytest.raises(AttributeError, match="no field"):
        screws.nothing


def test_entities_are_immutable():
    g = Gap(hull_vertices=np.zeros((3, 3)))
    with pytest.raises(ValueError):
        g.hull_vertices[0, 0] = 1
    with pytest.raises(AttributeError):
        g.volume_cm3 = 3


def test_component_from_mask():
    m = np.zeros((10, 20), bool)
    m[2:5, 3:9] = True
    c = Component.from_mask(m, label="pcb")
    assert c.bbox_xyxy.tolist() == [3, 2, 9, 5]
    assert c.area_px == 18
    np.testing.assert_allclose(c.center_xy, [5.5, 3.0])  # OpenCV convention: pixel centres are integers


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Screw(score=1.5), "score must be in"),
        (lambda: Screw(center_xy=(1, 2, 3)), "center_xy"),
        (lambda: Gap(hull_vertices=np.zeros((4, 2))), "hull_vertices"),
        (lambda: Change(change="exploded"), "change.change"),
        (lambda: Component(mask=np.zeros(5, bool)), "mask"),
        (lambda: Observation(rgb=np.zeros((4, 4), np.uint8)), r"\(H, W, 3\) uint8"),
        (lambda: Observation(rgb=np.zeros((0, 4, 3), np.uint8)), "non-empty"),
        (lambda: Observation(cloud=np.zeros((5, 2))), r"\(N, 3\)"),
        (lambda: Observation(cloud=np.zeros((5, 3)), cloud_fields={"label": np.zeros(4)}), "5 values"),
        (lambda: Observation(rgb=np.zeros((4, 4, 3), np.uint8), depth=np.zeros((3, 4))), "rgb size"),
        (lambda: Camera(K=np.zeros((3, 3))), "focal lengths"),
        (lambda: Transform(parent="a", child="b", matrix=np.ones((4, 4))), "not a rigid transform"),
    ],
)
def test_invalid_entities_are_refused(make, match):
    with pytest.raises(InputError, match=match):
        make()


@pytest.mark.parametrize(
    ("doc", "match"),
    [
        ("[]", "expected a JSON object"),
        ('{"schema": "other/2"}', 'expected "schema"'),
        ('{"schema": "reclaim.scene/1", "screws": {}}', r"screws: expected a list"),
        ('{"schema": "reclaim.scene/1", "screws": [{"radius": 3}]}', r"unknown field 'radius' \(did you mean 'radius_px'\?\)"),
        ('{"schema": "reclaim.scene/1", "screws": [{"center_xy": [1]}]}', r"screws\[0\].center_xy: expected a list of 2"),
        ('{"schema": "reclaim.scene/1", "components": [{"mask": {"size": [2, 2], "counts": [1]}}]}', "mask"),
        ('{"schema": "reclaim.scene/1", "image_size": "big"}', "image_size"),
        ("{not json", "not valid JSON"),
    ],
)
def test_bad_scene_json(doc, match):
    with pytest.raises(InputError, match=match):
        SceneReport.from_json(doc)


def test_rig_round_trip():
    cam = Camera.from_fov(640, 480, fx=500, name="monocular")
    t = np.eye(4)
    t[:3, 3] = [0.1, 0.2, 0.35]
    rig = Rig(cameras={"monocular": cam}, transforms=[Transform("world", "monocular", t)])
    assert Rig.from_dict(json.loads(json.dumps(rig.to_dict()))) == rig


def test_with_ids_assigns_unique_ids():
    s = Scene(screws=[Screw(), Screw(id="screw_0"), Screw()]).with_ids()
    assert s.screws.ids() == ["screw_1", "screw_0", "screw_2"]


def test_to_text_mentions_everything():
    rep = random_report(np.random.default_rng(3))
    text = rep.to_text()
    for e in rep.scene.entities():
        assert e.id in text


def test_json_schema_validates_reports():
    jsonschema = pytest.importorskip("jsonschema")
    schema = report_json_schema()
    for seed in range(5):
        jsonschema.validate(json.loads(random_report(np.random.default_rng(seed)).to_json()), schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"schema": SCHEMA, "screws": [{"bogus": 1}]}, schema)


def test_scene_get_and_entities():
    s = random_scene(np.random.default_rng(11))
    for e in s.entities():
        assert s.get(e.id) is e
    with pytest.raises(KeyError):
        s.get("nothing")
