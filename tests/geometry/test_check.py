import numpy as np
import pytest

from reclaim.errors import CalibrationError, InputError
from reclaim.geometry import Projector, make_transform, read_ruler_points, ruler_check
from reclaim.geometry.check import TRANSFORMATIONS, RulerPoints
from reclaim.geometry.synthetic import thesis_rig
from reclaim.scene import Rig, Transform


def _points(proj, rng, n=8, noise_px=0.0):
    W = np.column_stack([rng.uniform(-0.08, 0.08, (n, 2)), np.zeros(n)])
    mono = proj.to_pixels(W, "monocular", angle_deg=0.0) + rng.normal(0, noise_px, (n, 2))
    st = proj.to_pixels(W, "stereo", angle_deg=45.0, frame_angle_deg=0.0) + rng.normal(0, noise_px, (n, 2))
    nan = np.full(n, np.nan)
    return RulerPoints(tuple(f"p{i}" for i in range(n)), W, mono, st, nan, nan)


def test_exact_rig_gives_zero_errors():
    rig, joints = thesis_rig()
    proj = Projector.from_rig(rig, joints=joints)
    pts = _points(proj, np.random.default_rng(0))
    res = ruler_check(pts, proj)
    s = res.summary()
    for t in TRANSFORMATIONS:
        assert s[t]["n"] == 8
        assert s[t]["max_mm"] < 1e-6
    assert (res.sources["mono_to_world"] == "plane").all()


def test_a_misplaced_stereo_camera_shows_in_the_stereo_transformations():
    rng = np.random.default_rng(1)
    rig, joints = thesis_rig()
    true_proj = Projector.from_rig(rig, joints=joints)
    pts = _points(true_proj, rng, n=10, noise_px=0.2)
    # the calibration believes the stereo camera 3 mm off along world x
    shift = make_transform(None, (0.003, 0.0, 0.0))
    wrong = tuple(Transform(t.parent, t.child, shift @ t.matrix, t.depends_on) if t.child == "stereo" else t
                  for t in rig.transforms)
    bad = Projector.from_rig(Rig(cameras=rig.cameras, transforms=wrong), joints=joints)
    s = ruler_check(pts, bad).summary()
    assert s["mono_to_world"]["max_mm"] < 0.2 and s["world_to_mono"]["max_mm"] < 0.2
    for t in ("stereo_to_world", "world_to_stereo", "stereo_to_mono", "mono_to_stereo"):
        assert 2.0 < s[t]["mean_mm"] < 4.0, t
    assert s["world_to_stereo"]["mean_px"] > 5


def test_csv_round_trip_and_missing_views(tmp_path):
    rig, joints = thesis_rig()
    proj = Projector.from_rig(rig, joints=joints)
    pts = _points(proj, np.random.default_rng(2), n=4)
    rows = ["id,x_m,y_m,z_m,mono_u,mono_v,stereo_u,stereo_v,mono_depth_m"]
    for i in range(4):
        su, sv = ("", "") if i == 3 else pts.stereo_px[i]
        rows.append(f"{pts.ids[i]},{pts.world[i][0]},{pts.world[i][1]},{pts.world[i][2]},"
                    f"{pts.mono_px[i][0]},{pts.mono_px[i][1]},{su},{sv},{'0.35' if i == 0 else ''}")
    f = tmp_path / "points.csv"
    f.write_text("\n".join(rows) + "\n")
    got = read_ruler_points(f)
    assert got.ids == pts.ids and np.isnan(got.stereo_px[3]).all() and got.mono_depth[0] == 0.35
    res = ruler_check(got, proj)
    s = res.summary()
    assert s["mono_to_world"]["n"] == 4 and s["stereo_to_world"]["n"] == 3
    assert res.sources["mono_to_world"][0] == "depth"
    assert res.per_point()[3]["stereo_to_world_mm"] is None
    assert s["mono_to_world"]["max_mm"] < 1e-6


def test_csv_errors(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("id,x_m,y_m\np,1,2\n")
    with pytest.raises(InputError, match=r"missing columns \['z_m'"):
        read_ruler_points(f)
    f.write_text("id,x_m,y_m,z_m,mono_u,mono_v,stereo_u,stereo_v\np,1,2,abc,1,2,3,4\n")
    with pytest.raises(InputError, match="row 2 column z_m"):
        read_ruler_points(f)
    f.write_text("id,x_m,y_m,z_m,mono_u,mono_v,stereo_u,stereo_v\n")
    with pytest.raises(InputError, match="at least one row"):
        read_ruler_points(f)
    with pytest.raises(InputError, match="not found"):
        read_ruler_points(tmp_path / "nope.csv")
    rig, joints = thesis_rig()
    proj = Projector.from_rig(rig, joints=joints)
    e = np.zeros((0, 2))
    with pytest.raises(CalibrationError, match="no points"):
        ruler_check(RulerPoints((), np.zeros((0, 3)), e, e, np.zeros(0), np.zeros(0)), proj)
