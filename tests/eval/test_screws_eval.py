import numpy as np
import pytest

from reclaim.errors import InputError
from reclaim.eval.screws import Boxes, average_precision, pipeline_accuracy, read_box_lines, voc_ap


def test_voc_ap_of_known_curves():
    assert voc_ap(np.array([0.5, 1.0]), np.array([1.0, 1.0])) == pytest.approx(1.0)
    # half the objects found at precision 1, the rest never: AP 0.5
    assert voc_ap(np.array([0.25, 0.5]), np.array([1.0, 1.0])) == pytest.approx(0.5)
    # the envelope: a dip in precision is lifted by a later higher point
    assert voc_ap(np.array([0.5, 0.5, 1.0]), np.array([1.0, 0.5, 0.75])) == pytest.approx(0.5 + 0.5 * 0.75)


def test_average_precision_matches_boxes_greedily():
    t = [Boxes([[0, 0, 10, 10], [20, 20, 30, 30]], ["T8", "PH2"])]
    perfect = [Boxes([[0, 0, 10, 10], [20, 20, 30, 30]], ["T8", "PH2"], [0.9, 0.8])]
    assert average_precision(perfect, t)["ap"] == pytest.approx(1.0)
    # a duplicate and a false positive ranked above a true one
    noisy = [Boxes([[0, 0, 10, 10], [1, 0, 11, 10], [50, 50, 60, 60], [20, 20, 30, 30]], ["T8"] * 4,
                   [0.9, 0.85, 0.8, 0.7])]
    r = average_precision(noisy, t)
    assert r["tp"] == 2 and r["ap"] == pytest.approx(0.5 + 0.5 * 0.5)
    assert average_precision(perfect, t, label="PH2")["ap"] == pytest.approx(1.0)
    assert average_precision([Boxes(np.zeros((0, 4)), [])], t)["ap"] == 0.0


def test_box_lines_and_pipeline_accuracy(tmp_path):
    p = tmp_path / "boxes.txt"
    p.write_text("a.jpg 1,2,11,12,T8 20,20,30,30,PH2\nb.jpg\n")
    got = read_box_lines(p, root=tmp_path)
    assert len(got[str(tmp_path / "a.jpg")]) == 2 and len(got[str(tmp_path / "b.jpg")]) == 0
    p.write_text("a.jpg 1,2,11,T8\n")
    with pytest.raises(InputError, match="boxes.txt:1"):
        read_box_lines(p)
    assert pipeline_accuracy(0.9, 0.95, 0.97) == pytest.approx(0.9 * 0.95 * 0.97)
