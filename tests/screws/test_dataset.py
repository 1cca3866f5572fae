import numpy as np
import pytest

from reclaim.errors import InputError
from reclaim.scene import Scene, Screw
from reclaim.screws.dataset import (
    CLASSES,
    UNTYPED,
    CropSet,
    boxed_photo_crops,
    label_candidates,
    read_crop_folder,
    write_crop_folder,
)
from reclaim.screws.propose import Candidates


def _truth():
    return Scene(screws=[Screw(id="s0", label="screw", center_xy=(50, 50), radius_px=10, head_type="T8"),
                         Screw(id="a0", label="artefact", center_xy=(150, 50), radius_px=10),
                         Screw(id="s1", label="screw", center_xy=(50, 150), radius_px=12, head_type="PH2")],
                 image_size=(200, 200))


def test_candidates_get_the_type_and_offset_of_the_screw_they_cover():
    c = Candidates(np.array([[51.0, 50.0], [150.0, 50.0], [100.0, 100.0], [50.0, 151.0]]),
                   np.array([11.0, 10.0, 10.0, 12.0]), np.ones(4), np.full(4, "hough", dtype=object))
    lab, off, ids = label_candidates(c, _truth())
    assert [CLASSES[k] for k in lab] == ["T8", "artefact", "artefact", "PH2"]
    assert ids == ["s0", "a0", None, "s1"]
    assert off[0] == pytest.approx([-1 / 11, 0.0, np.log(10 / 11)], abs=1e-6)
    assert np.isnan(off[1]).all() and np.isnan(off[2]).all()
    # the offset moves the candidate onto the truth
    r = c.radius[3]
    assert c.center_xy[3] + off[3, :2] * r == pytest.approx([50.0, 150.0])


def test_crop_folder_round_trip_with_scale(tmp_path):
    rng = np.random.default_rng(0)
    cs = CropSet(rng.integers(0, 255, (3, 32, 32, 3), dtype=np.uint8), np.array([0, 3, 12]),
                 np.array([1.0, 2.0, 3.0], np.float32), np.array([[np.nan] * 3, [0.1, 0.0, 0.0], [0, 0.2, 0.1]],
                                                                  np.float32),
                 np.array(["a.png", "b.png", "c.png"], dtype=object))
    rows = [{"file": f, "image": "x", "x": 1, "y": 2, "radius": r, "mm_per_px": 0.1, "label": CLASSES[k],
             "dx": "" if k == 0 else o[0], "dy": "" if k == 0 else o[1], "dr": "" if k == 0 else o[2]}
            for f, r, k, o in zip(cs.files, [10, 20, 30], cs.labels, cs.offset, strict=True)]
    write_crop_folder(tmp_path, cs, rows)
    got = read_crop_folder(tmp_path, size=32)
    order = np.argsort(got.files)
    assert list(got.labels[order]) == [0, 3, 12]
    assert np.array_equal(got.images[order], cs.images)
    assert got.radius_mm[order] == pytest.approx([1.0, 2.0, 3.0])
    assert got.offset[order][1] == pytest.approx([0.1, 0.0, 0.0])
    # JSON names as folder names work too; an unknown folder is an error naming it
    (tmp_path / "torx8").mkdir()
    (tmp_path / "T8" / "b.png").rename(tmp_path / "torx8" / "b.png")
    assert sorted(read_crop_folder(tmp_path, size=16).labels) == [0, 3, 12]
    # a screw whose type nobody sorted goes into screw/: UNTYPED
    (tmp_path / "screw").mkdir()
    (tmp_path / "torx8" / "b.png").rename(tmp_path / "screw" / "b.png")
    assert sorted(read_crop_folder(tmp_path, size=16).labels) == [UNTYPED, 0, 12]
    (tmp_path / "screwdriver").mkdir()
    with pytest.raises(InputError, match="screwdriver"):
        read_crop_folder(tmp_path, size=16)
    with pytest.raises(InputError, match="not a folder"):
        read_crop_folder(tmp_path / "nothing", size=16)


def test_rendered_crops_are_labelled_from_the_truth():
    from reclaim.screws.dataset import render_crop_dataset

    seed = int(np.random.SeedSequence().entropy % 10_000) + 80_000
    d = render_crop_dataset([seed], size=32, image_size=(691, 493), family="board")
    assert len(d) > 10 and d.images.shape[1:] == (32, 32, 3)
    screws = d.labels > 0
    assert screws.any() and (~screws).any()
    assert np.isfinite(d.offset[screws]).all() and np.isnan(d.offset[~screws]).all()
    assert np.isfinite(d.radius_mm).all() and (d.radius_mm > 0.5).all()


def test_type_crops_are_every_true_screw_at_a_fixed_scale():
    from reclaim.screws.dataset import render_type_dataset
    from reclaim.synth import render_scene

    seed = int(np.random.SeedSequence().entropy % 10_000) + 80_000
    d = render_type_dataset([seed], family="board", size=32, window_mm=6.4, image_size=(691, 493), copies=2)
    _, truth = render_scene(np.random.default_rng(seed), "board", size=(691, 493), cloud=False)
    n = sum(1 for s in truth.screws if s.label == "screw")
    assert len(d) == 2 * n and d.images.shape[1:] == (32, 32, 3)
    assert (d.labels >= 1).all() and np.isnan(d.offset).all()
    true_mm = np.repeat([s.radius_mm for s in truth.screws if s.label == "screw"], 2)
    ratio = d.radius_mm / true_mm
    assert 0.85 < np.median(ratio) < 1.15 and ratio.std() > 0.005  # perturbed like refined circles


def test_unscrewed_drives_give_hole_artefact_crops(tmp_path):
    """Drives rendered with screws taken out: the empty holes where they were are artefact crops."""
    import csv

    from reclaim.screws.dataset import render_crop_dataset, unscrewed_edit
    from reclaim.synth.render import render

    seed = int(np.random.SeedSequence().entropy % 10_000) + 90_000
    render_crop_dataset([seed], size=32, image_size=(691, 493), p_unscrewed=1.0, jitter=1, out=tmp_path)
    rows = list(csv.DictReader(open(next(tmp_path.rglob("index.csv")), encoding="utf-8")))
    # the same drive, as the dataset drew it
    truth = render(np.random.default_rng(seed), "hdd", size=(691, 493), stage="lid_off", cloud=False,
                   edit=unscrewed_edit(seed)).truth
    holes = [a for a in truth.screws if a.id.startswith("hole_")]
    if not holes:
        pytest.skip("this drive had no screws on the unscrewed parts")
    near = [r for r in rows for h in holes
            if np.hypot(float(r["x"]) - h.center_xy[0], float(r["y"]) - h.center_xy[1]) < 0.5 * h.radius_px + 1]
    assert near and all(r["label"] == "artefact" for r in near)


def test_boxed_photos_give_untyped_screw_and_artefact_crops(tmp_path):
    """Candidates on a boxed box are UNTYPED screws, candidates far from every box artefacts, the ones
    half over a box are left out; each box adds jittered crops of its own circle."""
    from reclaim.eval.screws import Boxes
    from reclaim.io.images import write_image

    img = np.full((200, 300, 3), 120, np.uint8)
    write_image(tmp_path / "p.png", img)

    class _Det:
        def candidates(self, rgb, mm_per_px=None):
            return Candidates(np.array([[50.0, 50.0], [200.0, 100.0], [62.0, 50.0]]), np.array([10.0, 10.0, 10.0]),
                              np.ones(3), np.array(["hough"] * 3, dtype=object))

    boxes = {str(tmp_path / "p.png"): Boxes(np.array([[40.0, 40.0, 60.0, 60.0]]), np.array(["phillips"], dtype=object))}
    cs = boxed_photo_crops(boxes, _Det(), size=24, jitter=2)
    assert cs.images.shape == (4, 24, 24, 3)
    assert list(cs.labels) == [UNTYPED, 0, UNTYPED, UNTYPED]
    assert np.isnan(cs.radius_mm).all()
