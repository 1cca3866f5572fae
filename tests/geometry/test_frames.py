import numpy as np
import pytest

from reclaim.errors import CalibrationError, InputError
from reclaim.geometry import FrameGraph, Joint, invert_transform, make_transform, rotation_about
from reclaim.scene import Rig, Transform


def _random_T(rng):
    return make_transform(rng.normal(size=3), rng.normal(size=3))


def _graph(rng):
    g = FrameGraph()
    T = {k: _random_T(rng) for k in ("world_mono", "world_stereo", "stereo_right", "world_ee")}
    g.add("world", "monocular", T["world_mono"])
    g.add("world", "stereo", T["world_stereo"])
    g.add("stereo", "stereo_right", T["stereo_right"])
    g.add("world", "end_effector", T["world_ee"])
    g.add_joint("world", "table", axis=(1, 0, 0), origin=(0, 0.1, 0))
    return g, T


def test_lookup_composes_and_inverts():
    rng = np.random.default_rng(0)
    g, T = _graph(rng)
    np.testing.assert_allclose(g.lookup("world", "monocular"), T["world_mono"])
    np.testing.assert_allclose(g.lookup("monocular", "world"), np.linalg.inv(T["world_mono"]), atol=1e-12)
    expected = np.linalg.inv(T["world_mono"]) @ T["world_stereo"] @ T["stereo_right"]
    np.testing.assert_allclose(g.lookup("monocular", "stereo_right"), expected, atol=1e-12)
    np.testing.assert_allclose(g.lookup("stereo_right", "monocular") @ expected, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(g.lookup("stereo", "stereo"), np.eye(4))
    P = rng.normal(size=(50, 3))
    ref = (expected @ np.c_[P, np.ones(50)].T).T[:, :3]
    np.testing.assert_allclose(g.transform_points(P, "monocular", "stereo_right"), ref, atol=1e-12)


def test_table_joint_depends_on_the_angle():
    rng = np.random.default_rng(1)
    g, _ = _graph(rng)
    with pytest.raises(CalibrationError, match="table_angle"):
        g.lookup("world", "table")
    np.testing.assert_allclose(g.lookup("world", "table", state={"table_angle": 0.0}), np.eye(4), atol=1e-12)
    M = g.lookup("world", "table", state={"table_angle": 45.0})
    # a point on the axis does not move; the table normal tilts by 45 degrees about x
    np.testing.assert_allclose(M @ [0.3, 0.1, 0, 1], [0.3, 0.1, 0, 1], atol=1e-12)
    n = M[:3, :3] @ [0, 0, 1]
    np.testing.assert_allclose(n, [0, -np.sqrt(0.5), np.sqrt(0.5)], atol=1e-12)
    assert g.depends_on("monocular", "table") == {"table_angle"}
    assert g.depends_on("monocular", "stereo") == set()
    # lookups that avoid the joint need no state
    g.lookup("monocular", "stereo")


def test_lookup_across_states_keeps_points_on_the_table():
    g = FrameGraph()
    g.add_joint("world", "table", axis=(1, 0, 0))
    g.add("world", "cam", make_transform(None, (0, 0, 1.0)))
    p_table = np.array([[0.0, 0.2, 0.0]])
    p0 = g.transform_points(p_table, "cam", "table", state={"table_angle": 0})
    M = g.lookup_across("cam", {"table_angle": 90}, "cam", {"table_angle": 0}, via="table")
    p90 = (p0 @ M[:3, :3].T) + M[:3, 3]
    np.testing.assert_allclose(p90, [[0, 0, -0.8]], atol=1e-12)


def test_rotation_about_matches_rodrigues():
    rng = np.random.default_rng(4)
    axis = rng.normal(size=3)
    M = rotation_about(axis, 33.0)
    np.testing.assert_allclose(M[:3, :3], make_transform(axis / np.linalg.norm(axis) * np.radians(33))[:3, :3],
                               atol=1e-12)


@pytest.mark.parametrize("bad, match", [
    (np.zeros((4, 4)), "singular"),
    (np.diag([1.0, 1.0, -1.0, 1.0]), "not a rigid"),
    (np.diag([2.0, 1.0, 1.0, 1.0]), "not a rigid"),
    (np.full((4, 4), np.nan), "NaN"),
    (np.eye(3), "4x4"),
])
def test_bad_transforms(bad, match):
    with pytest.raises(CalibrationError, match=match):
        FrameGraph().add("a", "b", bad)


def test_tree_rules():
    g = FrameGraph()
    g.add("a", "b", np.eye(4))
    g.add("b", "c", np.eye(4))
    with pytest.raises(CalibrationError, match="already has parent"):
        g.add("x", "c", np.eye(4))
    with pytest.raises(CalibrationError, match="loop"):
        g.add("c", "a", np.eye(4))
    with pytest.raises(CalibrationError, match="own parent"):
        g.add("a", "a", np.eye(4))
    g.add_frame("lonely")
    with pytest.raises(CalibrationError, match="no chain"):
        g.lookup("a", "lonely")
    with pytest.raises(CalibrationError, match="unknown frame 'zz'"):
        g.lookup("a", "zz")
    with pytest.raises(InputError, match="state"):
        g.lookup("a", "b", state=45)


def test_from_rig_with_a_joint():
    rng = np.random.default_rng(6)
    M0 = _random_T(rng)
    rig = Rig(transforms=(Transform("world", "table", M0, depends_on="table_angle"),
                          Transform("world", "monocular", _random_T(rng))))
    j = Joint("world", "table", M0, axis=(0, 1, 0), origin=(0.2, 0, 0))
    g = FrameGraph.from_rig(rig, joints=[j])
    st = {"table_angle": 30.0}
    np.testing.assert_allclose(g.lookup("world", "table", state=st),
                               rotation_about((0, 1, 0), 30, (0.2, 0, 0)) @ M0, atol=1e-12)
    # default joint: the parent's x axis through its origin
    g2 = FrameGraph.from_rig(rig)
    np.testing.assert_allclose(g2.lookup("world", "table", state=st), rotation_about((1, 0, 0), 30) @ M0,
                               atol=1e-12)
    stored = {(t.parent, t.child): t for t in g.to_transforms()}
    assert stored[("world", "table")].depends_on == "table_angle"
    np.testing.assert_allclose(invert_transform(invert_transform(M0)), M0, atol=1e-12)
    assert Joint.from_dict(j.to_dict()).to_dict() == j.to_dict()


def test_joint_axis_travels_with_the_rig():
    import json

    from reclaim.geometry.frames import FrameGraph as _FG
    from reclaim.geometry.frames import Joint as _J
    from reclaim.scene import Rig as _Rig

    j = _J("world", "table", np.eye(4), axis=(0.0, 1.0, 0.0), origin=(0.1, 0.0, 0.0))
    rig = _Rig(transforms=(j.to_transform(),))
    back = _Rig.from_dict(json.loads(json.dumps(rig.to_dict())))
    assert back == rig
    a = _FG.from_rig(back).lookup("world", "table", state={"table_angle": 30.0})
    b = _FG.from_rig(_Rig(), joints=[j]).lookup("world", "table", state={"table_angle": 30.0})
    np.testing.assert_allclose(a, b, atol=1e-12)
