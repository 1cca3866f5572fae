"""COCO, VIA and Label Studio annotations: round trips, files as real tools write them, errors."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pycocotools import mask as cocomask
from pycocotools.coco import COCO
from scipy import ndimage

from reclaim.errors import InputError
from reclaim.io.annotations import (
    CocoDataset,
    classify_label,
    coco_json,
    describe_annotations,
    mask_to_polygons,
    polygons_to_mask,
    read_annotations,
    read_coco,
    read_coco_json,
    read_label_studio_json,
    read_via,
    read_via_json,
    rle_counts,
    via_json,
    write_coco,
    write_via,
)
from reclaim.io.images import write_image
from reclaim.scene import Component, Predicate, Scene, Screw, Wire

SETTINGS = settings(max_examples=30, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


# ------------------------------------------------------------------------------------------
# builders: random scenes with known ground truth
# ------------------------------------------------------------------------------------------


def star_polygon(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """A simple (non-self-intersecting) polygon: random radii at sorted angles."""
    n = int(rng.integers(3, 12))
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    cx, cy = rng.uniform(0.2 * w, 0.8 * w), rng.uniform(0.2 * h, 0.8 * h)
    r = rng.uniform(2, 0.45 * min(h, w), n)
    return np.stack([cx + r * np.cos(angles), cy + r * np.sin(angles)], axis=1)


def polygon_mask(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    m = np.zeros((h, w), np.uint8)
    cv2.fillPoly(m, [np.round(star_polygon(rng, h, w)).astype(np.int32)], 1)
    return m.astype(bool)


def random_scene(seed: int, *, holes: bool = True) -> Scene:
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(8, 90)), int(rng.integers(8, 120))
    comps = []
    for i in range(int(rng.integers(0, 4))):
        m = polygon_mask(rng, h, w)
        if holes and rng.random() < 0.3:
            m = m & ~polygon_mask(rng, h, w)  # possibly with holes and several parts
        comps.append(Component.from_mask(m, id=f"component_{i}",
                                         label=str(rng.choice(["pcb", "magnet", "platter"])),
                                         score=float(rng.random())))
    if rng.random() < 0.5:  # a box-only component (a detector's output)
        x0, y0 = rng.uniform(0, w / 2), rng.uniform(0, h / 2)
        comps.append(Component(id="component_box", label="arm", score=float(rng.random()),
                               bbox_xyxy=[x0, y0, x0 + rng.uniform(1, w / 2),
                                          y0 + rng.uniform(1, h / 2)],
                               center_xy=[rng.uniform(0, w), rng.uniform(0, h)],
                               area_px=int(rng.integers(0, 100)), height_m=float(rng.random())))
    screws = []
    for i in range(int(rng.integers(0, 5))):
        screws.append(Screw(id=f"screw_{i}", label=str(rng.choice(["screw", "artefact"])),
                            score=float(rng.random()),
                            center_xy=(rng.uniform(0, w), rng.uniform(0, h)),
                            radius_px=float(rng.uniform(0.5, 10)),
                            head_type=str(rng.choice(["T8", "PH2", "hex"])) if rng.random() < .5
                            else None,
                            type_score=float(rng.random()) if rng.random() < .5 else None,
                            world_xyz=rng.uniform(-1, 1, 3) if rng.random() < .3 else None))
    wires = []
    for i in range(int(rng.integers(0, 3))):
        lines = [rng.uniform(0, [w, h], size=(int(rng.integers(2, 6)), 2))
                 for _ in range(int(rng.integers(1, 3)))]
        mask = polygon_mask(rng, h, w) if rng.random() < 0.5 else None
        wires.append(Wire(id=f"wire_{i}", label="wire", score=float(rng.random()), mask=mask,
                          polylines=lines, length_px=float(rng.uniform(0, 100)),
                          width_px=float(rng.uniform(0, 5)),
                          cut_points_xy=rng.uniform(0, 50, (int(rng.integers(0, 3)), 2))))
    return Scene(components=comps, screws=screws, wires=wires, image_size=(h, w),
                 metadata={"file_name": f"img_{seed}.png", "image_id": int(seed % 100000) + 1,
                           "camera": "top"})


def _scene_with_components() -> Scene:
    return next(s for s in map(random_scene, range(100))
                if len(s.components) >= 2 and len(s.screws) and len(s.wires))


def test_builders_make_varied_scenes():
    scenes = [random_scene(s) for s in range(40)]
    assert sum(len(s.components) for s in scenes) > 40
    assert sum(len(s.screws) for s in scenes) > 40
    assert sum(len(s.wires) for s in scenes) > 15
    has_hole = [bool((ndimage.binary_fill_holes(c.mask) != c.mask).any())
                for s in scenes for c in s.components if c.mask is not None]
    assert any(has_hole) and not all(has_hole)


# ------------------------------------------------------------------------------------------
# COCO round trips
# ------------------------------------------------------------------------------------------


@SETTINGS
# image ids are seed % 100000 + 1: seeds that share one (0 and 100000) would get a new id from the
# writer, which keeps a set's image ids unique
@given(seeds=st.lists(st.integers(0, 2**31 - 1), min_size=1, max_size=3, unique_by=lambda s: s % 100_000))
def test_coco_round_trip_is_exact(tmp_path, seeds):
    scenes = {s.metadata["file_name"]: s for s in (random_scene(x) for x in seeds)}
    path = write_coco(tmp_path / "ann.json", scenes)
    ds = read_coco(path)
    assert list(ds.scenes) == list(scenes)
    for name, scene in scenes.items():
        back = ds.scenes[name]
        assert back == scene
        for a, b in zip(back.components, scene.components, strict=True):
            if b.mask is not None:
                np.testing.assert_array_equal(a.mask, b.mask)


def test_coco_written_file_is_standard(tmp_path):
    """pycocotools' own COCO API reads our file and decodes the same masks and boxes."""
    scene = _scene_with_components()
    path = write_coco(tmp_path / "std.json", [scene])
    api = COCO(str(path))
    img_id = scene.metadata["image_id"]
    anns = api.loadAnns(api.getAnnIds(imgIds=[img_id]))
    assert len(anns) == len(scene.components) + len(scene.screws) + len(scene.wires)
    by_name = {c["id"]: c["name"] for c in api.loadCats(api.getCatIds())}
    for comp, ann in zip(scene.components, anns, strict=False):
        assert by_name[ann["category_id"]] == comp.label
        if comp.mask is not None:
            np.testing.assert_array_equal(api.annToMask(ann).astype(bool), comp.mask)
            assert ann["area"] == comp.mask.sum() and ann["iscrowd"] == 0
    for ann in anns:
        if ann["reclaim"]["kind"] == "screw":
            r = ann["attributes"]["radius_px"]
            assert ann["bbox"][2] == pytest.approx(2 * r)
            assert len(ann["segmentation"][0]) == 64  # a 32-point circle polygon


def test_coco_scene_extras_round_trip():
    scene = random_scene(3).replace(
        predicates=[Predicate(id="p0", name="screw_fastens", args=("screw_0", "pcb_1"))],
        frame="world")
    back = read_coco_json(json.dumps(coco_json([scene]))).scenes[scene.metadata["file_name"]]
    assert back == scene and back.frame == "world" and str(back.predicates[0]).startswith("screw")


def test_coco_categories(tmp_path):
    scene = _scene_with_components()
    with pytest.raises(InputError, match="not among the categories"):
        coco_json([scene], categories=["nothing"])
    names = sorted({c.label for c in scene.components} | {"screw", "artefact", "T8", "PH2",
                                                          "hex", "wire", "arm"})
    doc = coco_json([scene], categories=names)
    assert [c["name"] for c in doc["categories"]] == names
    ds = read_coco_json(doc)
    assert [c["name"] for c in ds.categories] == names
    assert isinstance(ds, CocoDataset) and len(ds) == 1
    # a dataset written again keeps its categories and info
    again = coco_json(ds)
    assert again["categories"] == doc["categories"] and again["info"] == doc["info"]


def test_coco_edited_geometry_wins(tmp_path):
    """When another tool moves a box, the reclaim extra key no longer decides the geometry."""
    screw = Screw(id="screw_0", label="screw", head_type="T8", center_xy=(20.0, 30.0),
                  radius_px=5.0, score=0.5)
    doc = coco_json([Scene(screws=[screw], image_size=(60, 80),
                           metadata={"file_name": "a.png", "image_id": 1})])
    doc["annotations"][0]["bbox"] = [40.0, 10.0, 8.0, 12.0]
    back = read_coco_json(doc).scenes["a.png"].screws[0]
    assert back.center_xy.tolist() == [44.0, 16.0] and back.radius_px == 5.0
    assert back.head_type == "T8" and back.score == 0.5


# ------------------------------------------------------------------------------------------
# COCO files as other tools write them
# ------------------------------------------------------------------------------------------


def _foreign_coco(h: int = 40, w: int = 60) -> dict:
    m = np.zeros((h, w), np.uint8, order="F")
    m[5:20, 30:50] = 1
    m[10:12, 35:40] = 0
    compressed = cocomask.encode(m)
    runs = rle_counts(compressed["counts"]).tolist()
    circle = []
    for t in np.linspace(0, 2 * np.pi, 24, endpoint=False):
        circle += [12.0 + 4.0 * np.cos(t), 30.0 + 4.0 * np.sin(t)]
    return {
        "info": {"description": "hand-written", "year": 2024},
        "licenses": [{"id": 1, "name": "CC BY 4.0"}],
        "images": [{"id": 3, "file_name": "drive.jpg", "width": w, "height": h, "license": 1},
                   {"id": 4, "file_name": "empty.jpg", "width": w, "height": h}],
        "categories": [{"id": 1, "name": "pcb", "supercategory": "hdd"},
                       {"id": 2, "name": "T8", "supercategory": "screw"},
                       {"id": 3, "name": "wire"}, {"id": 4, "name": "magnet"},
                       {"id": 5, "name": "screw"}],
        "annotations": [
            # two-part polygon
            {"id": 10, "image_id": 3, "category_id": 1, "iscrowd": 0, "area": 1.0,
             "bbox": [1.0, 1.0, 20.0, 10.0],
             "segmentation": [[1, 1, 10, 1, 10, 8, 1, 8], [14.5, 2, 21, 2, 21, 11, 14.5, 11]]},
            # uncompressed RLE, crowd style
            {"id": 11, "image_id": 3, "category_id": 4, "iscrowd": 1,
             "segmentation": {"size": [h, w], "counts": runs}, "bbox": [30, 5, 20, 15]},
            # compressed RLE with counts as text
            {"id": 12, "image_id": 3, "category_id": 3, "iscrowd": 0,
             "segmentation": {"size": [h, w], "counts": compressed["counts"].decode()}},
            # a screw as a circle polygon, and one as a bare box
            {"id": 13, "image_id": 3, "category_id": 2, "segmentation": [circle],
             "bbox": [8, 26, 8, 8], "score": 0.75},
            {"id": 14, "image_id": 3, "category_id": 5, "bbox": [50.0, 30.0, 6.0, 6.0]},
            # a screw category outlined by an elongated polygon: not a screw head
            {"id": 15, "image_id": 3, "category_id": 5,
             "segmentation": [[2, 30, 30, 30, 30, 33, 2, 33]], "bbox": [2, 30, 28, 3]},
        ],
    }, m.astype(bool)


def test_read_foreign_coco_matches_pycocotools(tmp_path):
    doc, rle_mask = _foreign_coco()
    path = tmp_path / "foreign.json"
    path.write_text(json.dumps(doc))
    ds = read_coco(path)
    api = COCO(str(path))
    assert ds.info["year"] == 2024 and ds.licenses[0]["name"] == "CC BY 4.0"
    assert [c["name"] for c in ds.categories] == ["pcb", "T8", "wire", "magnet", "screw"]
    scene = ds.scenes["drive.jpg"]
    assert scene.image_size == (40, 60)
    assert scene.metadata == {"file_name": "drive.jpg", "image_id": 3, "license": 1}
    assert ds.scenes["empty.jpg"].components == Scene().components
    pcb, magnet, strip = scene.components
    np.testing.assert_array_equal(pcb.mask, api.annToMask(api.anns[10]).astype(bool))
    assert pcb.mask.sum() > 100 and pcb.bbox_xyxy.tolist() == [1.0, 1.0, 21.0, 11.0]
    assert pcb.area_px == pcb.mask.sum()
    np.testing.assert_array_equal(magnet.mask, rle_mask)
    assert magnet.label == "magnet" and magnet.area_px == rle_mask.sum()
    ys, xs = np.nonzero(rle_mask)
    np.testing.assert_allclose(magnet.center_xy, [xs.mean() + 0.5, ys.mean() + 0.5])
    assert strip.label == "screw" and strip.mask is not None  # elongated: stays a component
    (wire,) = scene.wires
    np.testing.assert_array_equal(wire.mask, rle_mask)
    assert wire.polylines == ()
    t8, bare = scene.screws
    assert (t8.label, t8.head_type, t8.score) == ("screw", "T8", 0.75)
    assert t8.center_xy.tolist() == [12.0, 30.0] and t8.radius_px == 4.0
    assert (bare.label, bare.head_type) == ("screw", None)
    assert bare.center_xy.tolist() == [53.0, 33.0] and bare.radius_px == 3.0
    assert [e.id for e in scene.screws] == ["screw_0", "screw_1"]


def test_label_rules_can_be_replaced():
    doc, _ = _foreign_coco()
    ds = read_coco_json(doc, screw_labels={"magnet"}, wire_labels=set())
    scene = ds.scenes["drive.jpg"]
    assert [c.label for c in scene.components] == ["pcb", "wire", "T8", "screw", "screw"]
    assert len(scene.wires) == 0
    assert not read_coco_json(doc, load_masks=False).scenes["drive.jpg"].components[0].mask


@pytest.mark.parametrize("name, kind", [
    ("T8", "screw"), ("torx8", "screw"), ("PH2", "screw"), ("pz1", "screw"), ("H2.5", "screw"),
    ("HexScrew", "screw"), ("PhillipsScrewHead", "screw"), ("artefact", "screw"),
    ("Screw", "screw"), ("wire", "wire"), ("Cable", "wire"), ("platter", "component"),
    ("flex_cable", "component"), ("pcb", "component"), ("head", "component"), ("", "component"),
])
def test_classify_label(name, kind):
    assert classify_label(name) == kind


def test_coco_image_size_from_image_dir(tmp_path):
    write_image(tmp_path / "a.png", np.zeros((21, 34, 3), np.uint8))
    doc = {"images": [{"id": 1, "file_name": "a.png"}], "categories": [], "annotations": []}
    assert read_coco_json(doc, image_dir=tmp_path).scenes["a.png"].image_size == (21, 34)
    with pytest.raises(InputError, match=r"images\[0\]: missing required key 'width'"):
        read_coco_json(doc)


# ------------------------------------------------------------------------------------------
# VIA
# ------------------------------------------------------------------------------------------


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), project=st.booleans())
def test_via_round_trip(tmp_path, seed, project):
    scene = random_scene(seed)
    path = write_via(tmp_path / "via.json", [scene], project=project)
    back = read_via(path)[scene.metadata["file_name"]]
    assert back.image_size == scene.image_size
    assert back.screws == scene.screws  # exact: floats, head types, scores, ids
    for a, b in zip(back.wires, scene.wires, strict=True):
        assert a.replace(mask=None) == b.replace(mask=None)
        if b.mask is not None:  # simply-connected wire masks come back exactly
            np.testing.assert_array_equal(a.mask, ndimage.binary_fill_holes(b.mask))
    # VIA has no empty regions: a component whose mask is empty is left out
    kept = [c for c in scene.components if c.mask is None or c.mask.any()]
    assert len(back.components) == len(kept)
    for a, b in zip(back.components, kept, strict=True):
        if b.mask is None:
            assert a == b
            continue
        filled = ndimage.binary_fill_holes(b.mask)  # VIA keeps outer contours only
        np.testing.assert_array_equal(a.mask, filled)
        if np.array_equal(filled, b.mask):
            assert a == b


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_via_polygon_masks_are_pixel_exact(seed):
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(3, 200)), int(rng.integers(3, 200))
    m = np.zeros((h, w), np.uint8)
    pts = np.stack([rng.uniform(0, w, 8), rng.uniform(0, h, 8)], axis=1)
    cv2.fillPoly(m, [np.round(cv2.convexHull(pts.astype(np.float32))).astype(np.int32)], 1)
    mask = m.astype(bool)
    assert np.array_equal(polygons_to_mask(mask_to_polygons(mask), (h, w)), mask)
    comp = Component.from_mask(mask, id="c", label="pcb")
    back = read_via_json(via_json([Scene(components=[comp], image_size=(h, w),
                                         metadata={"file_name": "x.png"})]))["x.png"]
    assert back.components[0] == comp


def test_mask_polygons_of_tiny_parts():
    m = np.zeros((6, 7), bool)
    m[1, 1] = True             # one pixel
    m[4, 2:5] = True           # a one-pixel-high line
    m[0:3, 5] = True           # a vertical line
    polys = mask_to_polygons(m)
    assert len(polys) == 3 and all(len(p) >= 3 for p in polys)
    np.testing.assert_array_equal(polygons_to_mask(polys, m.shape), m)


def _via_project() -> dict:
    """A VIA 2.0.10 project as the tool saves it (attributes, settings, id list)."""
    regions = [
        {"shape_attributes": {"name": "polygon", "all_points_x": [10, 40, 40, 10],
                              "all_points_y": [5, 5, 25, 25]},
         "region_attributes": {"type": "pcb", "quality": {"good": True}}},
        {"shape_attributes": {"name": "circle", "cx": 55.5, "cy": 12.25, "r": 3.5},
         "region_attributes": {"type": "T8"}},
        {"shape_attributes": {"name": "rect", "x": 2, "y": 30, "width": 6, "height": 4},
         "region_attributes": {"type": "magnet"}},
        {"shape_attributes": {"name": "ellipse", "cx": 30, "cy": 40, "rx": 8, "ry": 4,
                              "theta": 0.5},
         "region_attributes": {"type": "bay"}},
        {"shape_attributes": {"name": "polyline", "all_points_x": [1, 20, 30],
                              "all_points_y": [45, 44, 47]},
         "region_attributes": {"type": "wire"}},
        {"shape_attributes": {"name": "point", "cx": 70, "cy": 40},
         "region_attributes": {"type": "screw"}},
        {"shape_attributes": {"name": "circle", "cx": 60, "cy": 40, "r": 6},
         "region_attributes": {"type": "magnet"}},
    ]
    return {
        "_via_settings": {"ui": {"annotation_editor_height": 25}, "core": {"buffer_size": 18},
                          "project": {"name": "hdd"}},
        "_via_img_metadata": {
            "drive.jpg123456": {"filename": "drive.jpg", "size": 123456, "regions": regions,
                                "file_attributes": {"caption": "opened drive"}},
            "none.jpg-1": {"filename": "none.jpg", "size": -1, "regions": [],
                           "file_attributes": {}},
        },
        "_via_attributes": {"region": {"type": {"type": "dropdown", "options": {}}},
                            "file": {}},
        "_via_data_format_version": "2.0.10",
        "_via_image_id_list": ["drive.jpg123456", "none.jpg-1"],
    }


def test_read_via_project():
    scenes = read_via_json(_via_project(), image_sizes={"drive.jpg": (50, 80)})
    assert list(scenes) == ["drive.jpg", "none.jpg"]
    s = scenes["drive.jpg"]
    assert s.image_size == (50, 80)
    assert s.metadata == {"file_name": "drive.jpg", "image_id": "drive.jpg123456",
                          "file_attributes": {"caption": "opened drive"}}
    pcb, magnet, bay, disc = s.components
    # pixel centres inside the outline x 10..40, y 5..25, as pycocotools rasterises COCO
    assert pcb.label == "pcb" and pcb.mask[5:25, 10:40].all() and pcb.area_px == 20 * 30
    same = cocomask.decode(cocomask.frPyObjects([[10, 5, 40, 5, 40, 25, 10, 25]], 50, 80)[0])
    np.testing.assert_array_equal(pcb.mask, same.astype(bool))
    assert magnet.mask.sum() == 24 and magnet.mask[30:34, 2:8].all()
    assert bay.label == "bay" and abs(int(bay.mask.sum()) - np.pi * 8 * 4) < 12
    assert disc.label == "magnet" and abs(int(disc.mask.sum()) - np.pi * 36) < 12
    t8, point = s.screws
    assert (t8.label, t8.head_type, t8.radius_px) == ("screw", "T8", 3.5)
    assert t8.center_xy.tolist() == [55.5, 12.25]
    assert point.radius_px == 0 and point.center_xy.tolist() == [70.0, 40.0]
    (wire,) = s.wires
    np.testing.assert_array_equal(wire.polylines[0], [[1, 45], [20, 44], [30, 47]])
    # without any size source the regions' extent decides, and says so
    ext = read_via_json(_via_project())["drive.jpg"]
    assert ext.image_size == (48, 71) and ext.metadata["image_size_source"] == "regions"


def test_read_via_export_and_1x(tmp_path):
    export = _via_project()["_via_img_metadata"]
    write_image(tmp_path / "drive.jpg", np.zeros((50, 80, 3), np.uint8))
    path = tmp_path / "export.json"
    path.write_text(json.dumps(export))
    scenes = read_via(path, image_dir=tmp_path)
    assert scenes["drive.jpg"].image_size == (50, 80)
    assert read_annotations(path, image_dir=tmp_path)["drive.jpg"] == scenes["drive.jpg"]
    # VIA 1.x (the Mask R-CNN balloon sample): regions as a dict, no attributes
    balloon = {"34020010494_e5cb88e1c4_k.jpg1115004": {
        "fileref": "", "size": 1115004, "filename": "34020010494_e5cb88e1c4_k.jpg",
        "base64_img_data": "", "file_attributes": {},
        "regions": {"0": {"shape_attributes": {"name": "polygon",
                                               "all_points_x": [5, 30, 28, 6],
                                               "all_points_y": [4, 6, 25, 20]},
                          "region_attributes": {}}}}}
    (b,) = read_via_json(json.dumps(balloon)).values()
    assert len(b.components) == 1 and b.components[0].label == ""
    assert b.components[0].mask.sum() > 300


def test_via_regions_sharing_an_id_are_one_component():
    m = np.zeros((30, 40), bool)
    m[2:8, 2:9] = True
    m[15:25, 20:35] = True  # two separate parts
    comp = Component.from_mask(m, id="component_0", label="pcb", score=0.25)
    doc = via_json([Scene(components=[comp], image_size=(30, 40),
                          metadata={"file_name": "p.png"})])
    regions = doc["_via_img_metadata"]["p.png-1"]["regions"]
    assert len(regions) == 2 and {r["region_attributes"]["id"] for r in regions} == {"component_0"}
    back = read_via_json(doc)["p.png"]
    assert back.components[0] == comp


def test_via_edited_region_rederives_geometry():
    comp = Component.from_mask(np.pad(np.ones((5, 5), bool), 5), id="c0", label="pcb")
    doc = via_json([Scene(components=[comp], image_size=(15, 15),
                          metadata={"file_name": "e.png"})])
    region = doc["_via_img_metadata"]["e.png-1"]["regions"][0]
    region["shape_attributes"]["all_points_x"] = [1.5, 3.5, 3.5, 1.5]  # moved by a person
    region["shape_attributes"]["all_points_y"] = [1.5, 1.5, 3.5, 3.5]
    back = read_via_json(doc)["e.png"].components[0]
    assert back.area_px == 9 and back.bbox_xyxy.tolist() == [1.0, 1.0, 4.0, 4.0]


def test_via_attribute_values_edited_as_text():
    """VIA's editor turns numbers and lists into strings; reclaim's fields still read."""
    screw = Screw(id="s0", label="screw", center_xy=(5.0, 6.0), radius_px=2.0, score=0.5,
                  world_xyz=[0.1, 0.2, 0.3])
    doc = via_json([Scene(screws=[screw], image_size=(10, 10), metadata={"file_name": "t.png"})])
    attrs = doc["_via_img_metadata"]["t.png-1"]["regions"][0]["region_attributes"]
    assert attrs["world_xyz"] == "[0.1, 0.2, 0.3]"
    attrs["score"] = "0.5"
    assert read_via_json(doc)["t.png"].screws[0] == screw


# ------------------------------------------------------------------------------------------
# Label Studio
# ------------------------------------------------------------------------------------------


def test_read_label_studio():
    tasks = [{"id": 1, "data": {"image": "/data/upload/1/abc-drive.jpg"},
              "annotations": [{"result": [
                  {"type": "rectanglelabels", "original_width": 200, "original_height": 100,
                   "value": {"x": 10, "y": 20, "width": 25, "height": 30, "rotation": 0,
                             "rectanglelabels": ["pcb"]}},
                  {"type": "rectanglelabels", "original_width": 200, "original_height": 100,
                   "value": {"x": 50, "y": 50, "width": 5, "height": 10,
                             "rectanglelabels": ["PH2"]}},
                  {"type": "polygonlabels", "original_width": 200, "original_height": 100,
                   "value": {"points": [[60, 10], [90, 10], [90, 40]],
                             "polygonlabels": ["magnet"]}},
                  {"type": "choices", "value": {"choices": ["ok"]}},
              ]}]}]
    s = read_label_studio_json(json.dumps(tasks))["abc-drive.jpg"]
    assert s.image_size == (100, 200)
    pcb, magnet = s.components
    assert pcb.label == "pcb" and pcb.mask[20:50, 20:70].all() and pcb.area_px == 30 * 50
    assert magnet.mask.sum() > 400
    (ph2,) = s.screws
    assert ph2.head_type == "PH2" and ph2.center_xy.tolist() == [105.0, 55.0]
    assert ph2.radius_px == pytest.approx((10 + 10) / 4)


# ------------------------------------------------------------------------------------------
# RLE and description
# ------------------------------------------------------------------------------------------


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_rle_counts_matches_pycocotools(seed):
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(1, 300)), int(rng.integers(1, 300))
    m = np.asfortranarray((rng.random((h, w)) < rng.random()).astype(np.uint8))
    rle = cocomask.encode(m)
    runs = rle_counts(rle["counts"])
    assert runs.sum() == h * w
    again = cocomask.frPyObjects({"size": [h, w], "counts": runs.tolist()}, h, w)
    np.testing.assert_array_equal(cocomask.decode(again), m)


@pytest.mark.parametrize("counts, match", [("0a", "unfinished"), ("0 1", "alphabet"),
                                           ("\x7f", "alphabet"), ("oooooooo0", "32 bits")])
def test_rle_counts_refuses(counts, match):
    with pytest.raises(ValueError, match=match):
        rle_counts(counts)


def test_describe_annotations(tmp_path):
    doc, _ = _foreign_coco()
    (tmp_path / "c.json").write_text(json.dumps(doc))
    info = describe_annotations(tmp_path / "c.json")
    assert info["format"] == "coco" and info["images"] == 2 and info["annotations"] == 6
    assert info["kinds"] == {"component": 3, "screw": 2, "wire": 1}
    assert info["labels"] == {"T8": 1, "magnet": 1, "pcb": 1, "screw": 2, "wire": 1}
    assert info["shapes"] == {"bbox": 1, "polygon": 3, "rle": 2}
    (tmp_path / "v.json").write_text(json.dumps(_via_project()))
    info = describe_annotations(tmp_path / "v.json")
    assert info["format"] == "via-project" and info["images"] == 2
    assert info["shapes"] == {"circle": 2, "ellipse": 1, "point": 1, "polygon": 1, "polyline": 1,
                              "rect": 1}
    assert info["kinds"] == {"component": 4, "screw": 2, "wire": 1}
    (tmp_path / "x.json").write_text("[1, 2]")
    with pytest.raises(InputError, match=r"x\.json: not a COCO, VIA or Label Studio"):
        describe_annotations(tmp_path / "x.json")


# ------------------------------------------------------------------------------------------
# errors: file name + JSON path + expected + found
# ------------------------------------------------------------------------------------------


def _coco_with(change) -> dict:
    doc, _ = _foreign_coco()
    change(doc)
    return doc


COCO_ERRORS = [
    (lambda d: d["images"][1].update(width="abc"),
     r"ann\.json: images\[1\]\.width: expected an integer, found a string 'abc'"),
    (lambda d: d["images"][0].update(height=-4), r"images\[0\]\.height: expected an integer >= 1"),
    (lambda d: d["images"][0].pop("file_name"), r"images\[0\]: missing required key 'file_name'"),
    (lambda d: d.pop("images"), r"ann\.json: missing required key 'images'"),
    (lambda d: d.update(images={}), r"images: expected a list, found an object"),
    (lambda d: d["images"].append(dict(d["images"][0])), r"images\[2\]\.id: duplicate image id 3"),
    (lambda d: d["annotations"][2].update(image_id=99),
     r"annotations\[2\]\.image_id: the number 99 is not the id of any entry in images"),
    (lambda d: d["annotations"][0].update(category_id=42),
     r"annotations\[0\]\.category_id: the number 42 is not the id of any entry in categories"),
    (lambda d: d["annotations"][0].update(segmentation=[[1, 2, 3, 4, 5, 6, 7]]),
     r"annotations\[0\]\.segmentation\[0\]: expected x, y pairs, found an odd number \(7\)"),
    (lambda d: d["annotations"][0].update(segmentation=[[1, 2, 3, 4]]),
     r"segmentation\[0\]: a polygon needs at least 3 points, found 2"),
    (lambda d: d["annotations"][0]["segmentation"][1].__setitem__(3, float("nan")),
     r"annotations\[0\]\.segmentation\[1\]\[3\]: expected a finite number, found nan"),
    (lambda d: d["annotations"][0].update(bbox=[0, 0, -3, 4]),
     r"annotations\[0\]\.bbox: negative width or height"),
    (lambda d: d["annotations"][1]["segmentation"]["counts"].append(5),
     r"annotations\[1\]\.segmentation\.counts: run lengths add up to 2405, expected "
     r"height\*width = 2400"),
    (lambda d: d["annotations"][2]["segmentation"].update(counts="0a"),
     r"annotations\[2\]\.segmentation\.counts: not a compressed COCO RLE"),
    (lambda d: d["annotations"][2]["segmentation"].update(counts="PQ1"),
     r"segmentation\.counts: run lengths add up to"),
    (lambda d: d["annotations"][2]["segmentation"].update(size=[10, 10]),
     r"segmentation\.size: expected the image size \[40, 60\], found \[10, 10\]"),
    (lambda d: d["annotations"][3].update(score=1.5), r"annotations\[3\]\.score: expected a "
                                                      r"number in \[0, 1\]"),
    (lambda d: d["annotations"][4].pop("bbox"), r"annotations\[4\]: an annotation needs a "
                                                r"segmentation or a bbox"),
    (lambda d: d["categories"][0].update(name=7), r"categories\[0\]\.name: expected a string"),
    (lambda d: d["annotations"][0].update(reclaim={"kind": "gap"}),
     r"annotations\[0\]\.reclaim\.kind: expected one of"),
    (lambda d: d["annotations"][0].update(reclaim={"kind": "component", "area_px": "x"}),
     r"annotations\[0\]\.reclaim\.area_px: expected a int"),
]


@pytest.mark.parametrize("change, match", COCO_ERRORS)
def test_coco_errors(change, match):
    with pytest.raises(InputError, match=match):
        read_coco_json(_coco_with(change), name="ann.json")


def test_coco_file_errors(tmp_path):
    with pytest.raises(InputError, match=r"nope\.json: file not found"):
        read_coco(tmp_path / "nope.json")
    (tmp_path / "e.json").write_text("  ")
    with pytest.raises(InputError, match=r"e\.json: the file is empty"):
        read_coco(tmp_path / "e.json")
    (tmp_path / "t.json").write_text('{"images": [')
    with pytest.raises(InputError, match=r"t\.json: not valid JSON"):
        read_coco(tmp_path / "t.json")
    (tmp_path / "n.json").write_text('{"images": [], "x": NaN}')
    with pytest.raises(InputError, match=r"n\.json: not valid JSON: non-standard constant NaN"):
        read_coco(tmp_path / "n.json")
    (tmp_path / "l.json").write_text("[]")
    with pytest.raises(InputError, match=r"l\.json: expected an object, found a list"):
        read_coco(tmp_path / "l.json")
    with pytest.raises(InputError, match="image_size is not set"):
        coco_json([Scene(screws=[Screw(center_xy=(1, 1), radius_px=1)])])
    with pytest.raises(InputError, match="center_xy is not finite"):
        coco_json([Scene(screws=[Screw(center_xy=(np.nan, 1), radius_px=1)], image_size=(5, 5))])


def _via_with(change) -> dict:
    doc = _via_project()
    change(doc["_via_img_metadata"]["drive.jpg123456"])
    return doc


_R = r'_via_img_metadata\["drive\.jpg123456"\]'
VIA_ERRORS = [
    (lambda e: e.pop("filename"), r": missing required key 'filename'"),
    (lambda e: e.pop("regions"), r": missing required key 'regions'"),
    (lambda e: e.update(regions="none"), r"\.regions: expected a list, found a string"),
    (lambda e: e["regions"][0]["shape_attributes"]["all_points_x"].pop(),
     r"\.regions\[0\]\.shape_attributes: all_points_x has 3 values, all_points_y 4"),
    (lambda e: e["regions"][0]["shape_attributes"].update(all_points_x=[1, 2],
                                                          all_points_y=[1, 2]),
     r"\.regions\[0\]\.shape_attributes\.all_points_x: a polygon needs at least 3 points"),
    (lambda e: e["regions"][0]["shape_attributes"]["all_points_y"].__setitem__(1, "x"),
     r"\.regions\[0\]\.shape_attributes\.all_points_y\[1\]: expected a number, found a string"),
    (lambda e: e["regions"][1]["shape_attributes"].update(r=-2),
     r"\.regions\[1\]\.shape_attributes\.r: expected a number >= 0, found -2"),
    (lambda e: e["regions"][2]["shape_attributes"].update(width=-1),
     r"\.regions\[2\]\.shape_attributes\.width: expected a number >= 0"),
    (lambda e: e["regions"][3]["shape_attributes"].update(cx=float("inf")),
     r"\.regions\[3\]\.shape_attributes\.cx: expected a finite number, found inf"),
    (lambda e: e["regions"][1]["shape_attributes"].update(name="star"),
     r"\.regions\[1\]\.shape_attributes\.name: unsupported shape 'star'"),
    (lambda e: e["regions"][1].pop("shape_attributes"),
     r"\.regions\[1\]: missing required key 'shape_attributes'"),
    (lambda e: e["regions"][1].update(region_attributes={"kind": "wire"}),
     r"\.regions\[1\]\.shape_attributes\.name: a wire region must be one of"),
    (lambda e: e["regions"][1].update(region_attributes={"kind": "screw", "score": "high"}),
     r"\.regions\[1\]\.region_attributes\.score: expected a float"),
    (lambda e: e.update(file_attributes={"width": "wide", "height": 5}),
     r"\.file_attributes\.width: expected an integer, found a string 'wide'"),
]


@pytest.mark.parametrize("change, match", VIA_ERRORS)
def test_via_errors(change, match):
    with pytest.raises(InputError, match=r"via\.json: " + _R + match):
        read_via_json(_via_with(change), name="via.json")


def test_via_document_errors():
    with pytest.raises(InputError, match=r"v\.json: a VIA project needs the key "
                                         r"'_via_img_metadata'"):
        read_via_json({"_via_settings": {}}, name="v.json")
    with pytest.raises(InputError, match=r'v\.json: \["a"\]: expected an object, found the '
                                         r"number 3"):
        read_via_json({"a": 3}, name="v.json")
    with pytest.raises(InputError, match=r"regions reach beyond"):
        read_via_json({"a": {"filename": "a", "regions": [{"shape_attributes": {
            "name": "point", "cx": 1e9, "cy": 1}}]}})


def test_foreign_via_ids_do_not_merge_regions():
    square = {"name": "polygon", "all_points_x": [1, 5, 5, 1], "all_points_y": [1, 1, 5, 5]}
    other = {"name": "polygon", "all_points_x": [10, 15, 15], "all_points_y": [1, 1, 6]}
    doc = {"k": {"filename": "k.png", "regions": [
        {"shape_attributes": square, "region_attributes": {"label": "pcb", "id": "3"}},
        {"shape_attributes": other, "region_attributes": {"label": "pcb", "id": "3"}}]}}
    comps = read_via_json(doc, image_sizes={"k.png": (20, 20)})["k.png"].components
    assert [c.id for c in comps] == ["pcb_0", "pcb_1"]
    tri = cocomask.decode(cocomask.frPyObjects([[10, 1, 15, 1, 15, 6]], 20, 20)[0])
    assert [c.area_px for c in comps] == [16, int(tri.sum())]


def test_writers_are_atomic(tmp_path):
    path = tmp_path / "out.json"
    path.write_text("previous")
    bad = Scene(screws=[Screw(center_xy=(np.inf, 1), radius_px=1)], image_size=(5, 5))
    for writer in (write_coco, write_via):
        with pytest.raises(InputError, match="not finite"):
            writer(path, [bad])
        assert path.read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]
    good = random_scene(1)
    write_via(path, [good], indent=1)
    assert json.loads(path.read_text())["_via_data_format_version"] == "2.0.10"
