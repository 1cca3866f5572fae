"""reclaim.io.clouds: PLY / PCD / NPY readers and writers, depth maps, errors."""

from __future__ import annotations

import doctest
import struct

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reclaim.errors import InputError
from reclaim.io import _lzf, clouds
from reclaim.io.clouds import (
    depth_to_cloud,
    describe_cloud,
    encode_pcd,
    encode_ply,
    read_cloud,
    read_cloud_arrays,
    read_cloud_bytes,
    write_cloud,
    write_pcd,
    write_ply,
)
from reclaim.scene import Camera, Observation

PLY_DTYPES = ["i1", "u1", "i2", "u2", "i4", "u4", "f4", "f8"]
PCD_DTYPES = PLY_DTYPES + ["i8", "u8"]


def random_field(rng: np.random.Generator, n: int, dtype: str, k: int = 0) -> np.ndarray:
    dt = np.dtype(dtype)
    shape = (n,) if k == 0 else (n, k)
    if dt.kind == "f":
        return (rng.normal(size=shape) * 10.0 ** rng.integers(-3, 4)).astype(dt)
    info = np.iinfo(dt)
    return rng.integers(info.min, info.max, size=shape, dtype=dt, endpoint=True)


def random_cloud(seed: int, n: int, dtypes: list[str]):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(n, 3)) * rng.choice([0.01, 1.0, 100.0])
    fields: dict[str, np.ndarray] = {}
    if rng.random() < 0.7:
        fields["rgb"] = rng.integers(0, 256, (n, 3), dtype=np.uint8)
    if rng.random() < 0.5:
        fields["label"] = rng.integers(0, 2**32, n, dtype=np.uint32)
    if rng.random() < 0.5:
        fields["normal"] = random_field(rng, n, str(rng.choice(["f4", "f8"])), 3)
    if rng.random() < 0.5:
        fields["intensity"] = random_field(rng, n, "f4")
    for j in range(int(rng.integers(0, 4))):
        fields[f"extra{j}"] = random_field(rng, n, str(rng.choice(dtypes)))
    if rng.random() < 0.4:
        fields["hist"] = random_field(rng, n, str(rng.choice(dtypes)), int(rng.integers(2, 6)))
    return pts, fields


def assert_same(obs: Observation, pts: np.ndarray, fields: dict[str, np.ndarray]) -> None:
    np.testing.assert_array_equal(obs.cloud, pts)
    assert obs.cloud.dtype == np.float64
    assert set(obs.cloud_fields) == set(fields)
    for k, v in fields.items():
        got = obs.cloud_fields[k]
        assert got.dtype == v.dtype, k
        assert got.shape == v.shape, k
        np.testing.assert_array_equal(got, v, err_msg=k)


# ------------------------------------------------------------------------------------------
# round trips
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("encoding", clouds.PLY_ENCODINGS)
@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 40), f32=st.booleans())
def test_ply_round_trip(encoding, seed, n, f32):
    pts, fields = random_cloud(seed, n, PLY_DTYPES)
    if f32:
        pts = pts.astype(np.float32).astype(np.float64)
    data = encode_ply(pts, fields, encoding=encoding, points_dtype="float32" if f32 else "float64")
    obs = read_cloud_bytes(data, format="ply")
    assert_same(obs, pts, fields)
    assert obs.meta["encoding"] == encoding and obs.meta["n_points_file"] == n


@pytest.mark.parametrize("encoding", clouds.PCD_ENCODINGS)
@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 40), f32=st.booleans())
def test_pcd_round_trip(encoding, seed, n, f32):
    pts, fields = random_cloud(seed, n, PCD_DTYPES)
    if f32:
        pts = pts.astype(np.float32).astype(np.float64)
    data = encode_pcd(pts, fields, encoding=encoding, points_dtype="float32" if f32 else "float64")
    obs = read_cloud_bytes(data, format="pcd")
    assert_same(obs, pts, fields)
    assert obs.meta["encoding"] == encoding


@pytest.mark.parametrize("suffix,encoding", [(".ply", None), (".ply", "ascii"), (".pcd", None),
                                             (".pcd", "binary_compressed"), (".npz", None)])
def test_write_cloud_read_cloud_files(tmp_path, suffix, encoding):
    pts, fields = random_cloud(7, 500, PLY_DTYPES)
    path = write_cloud(tmp_path / f"c{suffix}", pts, fields, encoding=encoding)
    obs = read_cloud(path)
    assert_same(obs, pts, fields)
    assert obs.source == {"cloud": str(path)}
    assert [p.name for p in tmp_path.iterdir()] == [f"c{suffix}"]  # no temp file left
    # writing the observation again reproduces it
    again = read_cloud(write_cloud(tmp_path / f"d{suffix}", obs, encoding=encoding))
    assert_same(again, pts, fields)


def test_npy_points_only(tmp_path):
    pts = np.random.default_rng(3).normal(size=(20, 3))
    obs = read_cloud(write_cloud(tmp_path / "p.npy", pts))
    np.testing.assert_array_equal(obs.cloud, pts)
    assert obs.cloud_fields == {} and obs.meta["format"] == "npy"
    with pytest.raises(InputError, match="write .npz to keep"):
        write_cloud(tmp_path / "q.npy", pts, {"label": np.zeros(20, np.int32)})


def test_alpha_round_trip():
    rng = np.random.default_rng(11)
    pts = rng.normal(size=(30, 3))
    f = {"rgb": rng.integers(0, 256, (30, 3), dtype=np.uint8),
         "alpha": rng.integers(0, 256, 30, dtype=np.uint8)}
    for enc in clouds.PCD_ENCODINGS:
        data = encode_pcd(pts, f, encoding=enc)
        assert b"FIELDS x y z rgba" in data
        assert_same(read_cloud_bytes(data, format="pcd"), pts, f)
    for enc in clouds.PLY_ENCODINGS:
        assert_same(read_cloud_bytes(encode_ply(pts, f, encoding=enc)), pts, f)


def test_pcd_rgb_packing_matches_pcl_layout():
    """PCL packs rgb as 0x00RRGGBB in a float (binary); check the bytes we write."""
    rgb = np.array([[1, 2, 3], [255, 128, 0]], np.uint8)
    data = encode_pcd(np.zeros((2, 3), np.float32), {"rgb": rgb}, points_dtype="float32")
    body = data[data.index(b"DATA binary\n") + 12:]
    packed = np.frombuffer(body, "<u4").reshape(2, 4)[:, 3]
    assert packed.tolist() == [0x010203, 0xFF8000]
    assert b"TYPE F F F F" in data


@pytest.mark.parametrize("encoding", clouds.PCD_ENCODINGS)
def test_organised_round_trip_with_nan_padding(tmp_path, encoding):
    rng = np.random.default_rng(5)
    h, w = 12, 17
    grid = rng.normal(size=(h * w, 3))
    hole = rng.random(h * w) < 0.3
    grid[hole] = np.nan
    rgb = rng.integers(0, 256, (h * w, 3), dtype=np.uint8)
    path = write_pcd(tmp_path / "o.pcd", grid, {"rgb": rgb}, encoding=encoding,
                     organized_shape=(h, w))
    obs = read_cloud(path)
    assert obs.meta["organized_shape"] == [h, w]
    assert obs.meta["n_invalid"] == hole.sum() and len(obs.cloud) == (~hole).sum()
    np.testing.assert_array_equal(obs.cloud_fields["index"], np.flatnonzero(~hole))
    np.testing.assert_array_equal(obs.cloud, grid[~hole])
    np.testing.assert_array_equal(obs.cloud_fields["rgb"], rgb[~hole])
    # the observation (with dropped points) writes back into the same grid
    again = read_cloud(write_cloud(tmp_path / "p.pcd", obs, encoding=encoding), drop_invalid=False)
    assert again.meta["organized_shape"] == [h, w]
    np.testing.assert_array_equal(again.cloud, grid)
    np.testing.assert_array_equal(again.cloud_fields["rgb"][~hole], rgb[~hole])
    np.testing.assert_array_equal(again.cloud_fields["index"], np.arange(h * w))
    pts, fields, meta = read_cloud_arrays(path)
    assert len(pts) == h * w and np.isnan(pts[hole]).all() and meta["n_invalid"] == hole.sum()


# ------------------------------------------------------------------------------------------
# PCL's own files
# ------------------------------------------------------------------------------------------


def _pcl(shared_data, name):
    return shared_data / "pcl-clouds" / name


def test_pcl_table_scene_mug(shared_data):
    obs = read_cloud(_pcl(shared_data, "table_scene_mug_stereo_textured.pcd"))
    assert obs.meta["encoding"] == "binary_compressed"
    assert obs.meta["organized_shape"] == [480, 640]
    assert obs.meta["n_points_file"] == 307_200
    assert len(obs.cloud) == 209_280 and obs.meta["n_invalid"] == 307_200 - 209_280
    assert np.isfinite(obs.cloud).all()
    z = obs.cloud[:, 2]
    assert 0.5 < z.min() and z.max() < 3.0  # a tabletop 0.7 .. 2.6 m from the stereo camera
    idx = obs.cloud_fields["index"]
    assert idx.dtype == np.int64 and (np.diff(idx) > 0).all() and idx.max() < 307_200
    rgb = obs.cloud_fields["rgb"]
    assert rgb.shape == (209_280, 3) and rgb.dtype == np.uint8 and rgb.std() > 10
    # organised: neighbours in the grid are neighbours in space (median step < 1 cm)
    row, col = np.divmod(idx, 640)
    same_row = (np.diff(idx) == 1)
    step = np.linalg.norm(np.diff(obs.cloud, axis=0)[same_row], axis=1)
    assert np.median(step) < 0.01
    assert (np.diff(row)[same_row] == 0).all() and col.max() <= 639


def test_pcl_milk_cartoon(shared_data):
    obs = read_cloud(_pcl(shared_data, "milk_cartoon_all_small_clorox.pcd"))
    assert obs.meta["organized_shape"] == [480, 640]
    assert obs.meta["n_points_file"] == 307_200
    assert 0 < len(obs.cloud) < 307_200
    assert len(obs.cloud) + obs.meta["n_invalid"] == 307_200
    assert set(obs.cloud_fields) == {"rgb", "alpha", "index"}
    assert np.all(np.abs(obs.cloud) < 5)


@pytest.mark.parametrize("name", ["milk.pcd", "milk_color.pcd",
                                  "table_scene_mug_stereo_textured.pcd",
                                  "milk_cartoon_all_small_clorox.pcd"])
def test_pcl_binary_compressed_decodes(shared_data, name):
    path = _pcl(shared_data, name)
    data = path.read_bytes()
    assert b"DATA binary_compressed" in data
    obs = read_cloud(path)
    assert len(obs.cloud) > 1000 and np.isfinite(obs.cloud).all()
    assert np.all(np.abs(obs.cloud) < 5) and np.ptp(obs.cloud, axis=0).min() > 0.05
    # the pure-Python decoder gives the same bytes as the default one
    k = data.index(b"DATA binary_compressed\n") + len(b"DATA binary_compressed\n")
    csize, usize = struct.unpack_from("<II", data, k)
    block = data[k + 8:k + 8 + csize]
    assert _lzf.decompress_py(block, usize) == _lzf.decompress(block, usize)


def test_pcl_milk_and_milk_color_agree(shared_data):
    a = read_cloud(_pcl(shared_data, "milk.pcd"))
    b = read_cloud(_pcl(shared_data, "milk_color.pcd"))
    assert len(a.cloud) == len(b.cloud) == 13_704
    np.testing.assert_array_equal(a.cloud, b.cloud)
    assert "rgb" in b.cloud_fields and "rgb" not in a.cloud_fields


def test_pcl_sac_plane_ascii_normals(shared_data):
    obs = read_cloud(_pcl(shared_data, "sac_plane_test.pcd"))
    assert obs.meta["encoding"] == "ascii" and len(obs.cloud) == 3283
    assert set(obs.cloud_fields) == {"normal", "curvature"}
    n = obs.cloud_fields["normal"].astype(np.float64)
    assert n.shape == (3283, 3)
    assert np.isnan(n).any(axis=1).sum() == 15  # the file has 15 points without a normal
    n = n[np.isfinite(n).all(axis=1)]
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-3)
    # the first value of the first data line
    assert obs.cloud[0, 0] == np.float64(np.float32(1.068))
    # most points lie on a plane whose normal the stored normals agree with
    c = obs.cloud - np.median(obs.cloud, axis=0)
    plane_n = np.linalg.svd(c - c.mean(0), full_matrices=False)[2][2]
    assert np.median(np.abs(n @ plane_n)) > 0.9


def test_pcl_cube_ply(shared_data):
    obs = read_cloud(_pcl(shared_data, "cube.ply"))
    assert obs.cloud.shape == (24, 3)
    assert set(np.unique(obs.cloud)) == {-1.0, 1.0}
    assert len({tuple(p) for p in obs.cloud}) == 8
    assert obs.meta["elements"] == {"vertex": 24, "face": 12}
    assert obs.meta["comments"] == ["VCGLIB generated"]
    # truncating the face list is detected
    data = _pcl(shared_data, "cube.ply").read_bytes()
    with pytest.raises(InputError, match="truncated"):
        read_cloud_bytes(data[:-5], format="ply", name="cube-cut.ply")


# ------------------------------------------------------------------------------------------
# PLY variants
# ------------------------------------------------------------------------------------------

ASCII_PLY = (
    "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\nobj_info scanner 7\r\n"
    "element face 2\r\nproperty list uchar int vertex_indices\r\nproperty uchar flags\r\n"
    "element vertex 3\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\n"
    "property uchar red\r\nproperty uchar green\r\nproperty uchar blue\r\n"
    "property float nx\r\nproperty float ny\r\nproperty float nz\r\n"
    "property int label\r\nproperty float32 intensity\r\nproperty int8 q\r\n"
    "element edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\n"
    "end_header\r\n"
    "3 0 1 2 9\r\n4 0 1 2 0 8\r\n"
    "0.5 1 2 255 0 10 0 0 1 7 0.25 -3\r\n"
    "1.5 -1 2e-3 0 255 20 0 1 0 8 0.5 127\r\n"
    "nan 0 0 1 2 3 1 0 0 -1 1 0\r\n"
    "0 1\r\n"
)


def test_ply_ascii_crlf_lists_before_vertex_and_extras():
    obs = read_cloud_bytes(ASCII_PLY.encode(), format="ply", name="hand.ply")
    assert obs.meta["n_invalid"] == 1 and len(obs.cloud) == 2
    np.testing.assert_array_equal(obs.cloud, [[0.5, 1, 2], [1.5, -1, np.float32(2e-3)]])
    assert obs.cloud_fields["rgb"].tolist() == [[255, 0, 10], [0, 255, 20]]
    assert obs.cloud_fields["normal"].tolist() == [[0, 0, 1], [0, 1, 0]]
    assert obs.cloud_fields["label"].dtype == np.int32
    assert obs.cloud_fields["label"].tolist() == [7, 8]
    assert obs.cloud_fields["q"].dtype == np.int8 and obs.cloud_fields["q"].tolist() == [-3, 127]
    assert obs.cloud_fields["intensity"].dtype == np.float32
    assert obs.meta["comments"] == ["made by hand", "scanner 7"]
    all_pts = read_cloud_bytes(ASCII_PLY.encode(), format="ply", drop_invalid=False)
    assert len(all_pts.cloud) == 3 and np.isnan(all_pts.cloud[2, 0])


def _binary_ply_with_faces(endian: str, face_lens: list[int]) -> tuple[bytes, np.ndarray]:
    rng = np.random.default_rng(2)
    verts = rng.normal(size=(5, 3)).astype(np.float32)
    name = "binary_little_endian" if endian == "<" else "binary_big_endian"
    head = (f"ply\nformat {name} 1.0\nelement face {len(face_lens)}\n"
            "property list uchar uint vertex_indices\nproperty float quality\n"
            "element vertex 5\nproperty float32 x\nproperty float32 y\nproperty float32 z\n"
            "property ushort label\nend_header\n").encode()
    body = b""
    for n in face_lens:
        body += struct.pack(endian + "B", n) + struct.pack(endian + "I" * n, *range(n))
        body += struct.pack(endian + "f", 0.5)
    for i, v in enumerate(verts):
        body += struct.pack(endian + "fffH", *v, 100 + i)
    return head + body, verts


@pytest.mark.parametrize("endian", ["<", ">"])
@pytest.mark.parametrize("face_lens", [[3, 3, 3], [3, 4, 0, 5]])
def test_ply_binary_list_element_before_vertex(endian, face_lens):
    data, verts = _binary_ply_with_faces(endian, face_lens)
    obs = read_cloud_bytes(data, format="ply")
    np.testing.assert_array_equal(obs.cloud, verts.astype(np.float64))
    assert obs.cloud_fields["label"].tolist() == [100, 101, 102, 103, 104]
    assert obs.cloud_fields["label"].dtype == np.uint16
    with pytest.raises(InputError, match="truncated"):
        read_cloud_bytes(data[:-1], format="ply", name="cut.ply")


def test_ply_float_colours_and_grouped_properties():
    head = ("ply\nformat ascii 1.0\nelement vertex 2\nproperty double x\nproperty double y\n"
            "property double z\nproperty float r\nproperty float g\nproperty float b\n"
            "property float f_0\nproperty float f_1\nproperty float f_2\nproperty float label\n"
            "end_header\n")
    body = "0 0 0 1.0 0.5 0 1 2 3 4\n1 1 1 0 0 0.2 5 6 7 5\n"
    obs = read_cloud_bytes((head + body).encode(), format="ply")
    assert obs.cloud_fields["rgb"].tolist() == [[255, 128, 0], [0, 0, 51]]
    assert obs.cloud_fields["f"].tolist() == [[1, 2, 3], [5, 6, 7]]
    assert obs.cloud_fields["label"].dtype == np.int64
    assert obs.cloud_fields["label"].tolist() == [4, 5]


# ------------------------------------------------------------------------------------------
# PCD variants
# ------------------------------------------------------------------------------------------


def test_pcd_v05_header_padding_count_and_label():
    rng = np.random.default_rng(9)
    n = 6
    xyz = rng.normal(size=(n, 3)).astype(np.float32)
    hist = rng.random((n, 4)).astype(np.float32)
    label = rng.integers(0, 2**32, n, dtype=np.uint32)
    rec = np.zeros(n, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("_", "u1", (4,)),
                             ("fpfh", "<f4", (4,)), ("label", "<u4")])
    rec["x"], rec["y"], rec["z"], rec["fpfh"], rec["label"] = *xyz.T, hist, label
    head = (f"# .PCD v.5 - Point Cloud Data file format\nVERSION .5\nFIELDS x y z _ fpfh label\n"
            f"SIZE 4 4 4 1 4 4\nTYPE F F F U F U\nCOUNT 1 1 1 4 4 1\nWIDTH {n}\nHEIGHT 1\n"
            f"POINTS {n}\nDATA binary\n").encode()
    obs = read_cloud_bytes(head + rec.tobytes(), format="pcd")
    np.testing.assert_array_equal(obs.cloud, xyz.astype(np.float64))
    assert set(obs.cloud_fields) == {"fpfh", "label"}
    np.testing.assert_array_equal(obs.cloud_fields["fpfh"], hist)
    np.testing.assert_array_equal(obs.cloud_fields["label"], label)
    assert "viewpoint" not in obs.meta and obs.meta["version"] == ".5"


def test_pcd_ascii_packed_rgb_as_float_bits_and_as_integer():
    # old writers: the float whose bits are 0x00RRGGBB; PCL today: the uint32 itself
    packed = np.array([0x00FF8001, 0x00000A0B], np.uint32)
    as_float = packed.view(np.float32)
    head = ("VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
            "WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n")
    for tokens in ([repr(float(v)) for v in as_float], [str(int(v)) for v in packed]):
        body = "".join(f"0 1 2 {t}\n" for t in tokens)
        obs = read_cloud_bytes((head + body).encode(), format="pcd")
        assert obs.cloud_fields["rgb"].tolist() == [[255, 128, 1], [0, 10, 11]]


def test_pcd_columns_alias_and_no_width():
    data = b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 2\nDATA ascii\n1 2 3\n4 5 6\n"
    obs = read_cloud_bytes(data)  # format sniffed
    assert obs.meta["format"] == "pcd" and obs.cloud.tolist() == [[1, 2, 3], [4, 5, 6]]
    data = b"COLUMNS x y z\nSIZE 4 4 4\nWIDTH 1\nDATA ascii\n1 2 3\n"
    assert read_cloud_bytes(data, format="pcd").cloud.tolist() == [[1, 2, 3]]


# ------------------------------------------------------------------------------------------
# NPY / NPZ
# ------------------------------------------------------------------------------------------


def test_npy_six_columns_rgb_and_extra_columns(tmp_path):
    rng = np.random.default_rng(4)
    pts = rng.normal(size=(50, 3))
    rgb = rng.integers(0, 256, (50, 3))
    np.save(tmp_path / "six.npy", np.hstack([pts, rgb]))
    obs = read_cloud(tmp_path / "six.npy")
    np.testing.assert_array_equal(obs.cloud, pts)
    assert obs.cloud_fields["rgb"].dtype == np.uint8
    np.testing.assert_array_equal(obs.cloud_fields["rgb"], rgb)
    extra = rng.random((50, 2))
    np.save(tmp_path / "five.npy", np.hstack([pts, extra]).astype(np.float32))
    obs = read_cloud(tmp_path / "five.npy")
    assert set(obs.cloud_fields) == {"c3", "c4"}
    np.testing.assert_array_equal(obs.cloud_fields["c4"], extra[:, 1].astype(np.float32))
    # six columns that are not colours stay columns
    np.save(tmp_path / "six_f.npy", np.hstack([pts, extra, extra[:, :1]]))
    assert set(read_cloud(tmp_path / "six_f.npy").cloud_fields) == {"c3", "c4", "c5"}


def test_npz_fields_and_ignored_arrays(tmp_path):
    rng = np.random.default_rng(8)
    pts = rng.normal(size=(10, 3))
    lab = rng.integers(0, 5, 10)
    np.savez(tmp_path / "c.npz", points=pts, label=lab, K=np.eye(3))
    obs = read_cloud(tmp_path / "c.npz")
    np.testing.assert_array_equal(obs.cloud, pts)
    np.testing.assert_array_equal(obs.cloud_fields["label"], lab)
    assert "K" not in obs.cloud_fields and "ignored" in obs.meta["warnings"][0]
    np.savez(tmp_path / "d.npz", xyzw=pts)
    with pytest.raises(InputError, match="named 'points'"):
        read_cloud(tmp_path / "d.npz")


def test_npy_structured_array(tmp_path):
    rec = np.zeros(4, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("intensity", "u2")])
    rec["x"] = [1, 2, 3, 4]
    rec["intensity"] = [9, 8, 7, 6]
    np.save(tmp_path / "s.npy", rec)
    obs = read_cloud(tmp_path / "s.npy")
    assert obs.cloud[:, 0].tolist() == [1, 2, 3, 4]
    assert obs.cloud_fields["intensity"].tolist() == [9, 8, 7, 6]


@pytest.mark.parametrize("arr", [np.zeros((5, 2)), np.zeros((4, 3, 3)), np.zeros(3),
                                 np.array([["a", "b", "c"]])])
def test_npy_wrong_shapes(tmp_path, arr):
    np.save(tmp_path / "bad.npy", arr)
    with pytest.raises(InputError, match=r"bad\.npy.*expected an \(N, 3\)"):
        read_cloud(tmp_path / "bad.npy")


def test_npy_object_and_truncated(tmp_path):
    np.save(tmp_path / "o.npy", np.array([[1, 2, 3]], dtype=object), allow_pickle=True)
    with pytest.raises(InputError, match="object arrays are not loaded"):
        read_cloud(tmp_path / "o.npy")
    np.save(tmp_path / "t.npy", np.zeros((100, 3)))
    data = (tmp_path / "t.npy").read_bytes()
    (tmp_path / "t.npy").write_bytes(data[:-8])
    with pytest.raises(InputError, match="truncated"):
        read_cloud(tmp_path / "t.npy")


# ------------------------------------------------------------------------------------------
# depth maps
# ------------------------------------------------------------------------------------------


def test_depth_to_cloud_projects_back_to_its_pixels():
    rng = np.random.default_rng(12)
    h, w = 48, 64
    K = np.array([[80.0, 0.5, 31.2], [0, 82.0, 23.7], [0, 0, 1]])
    cam = Camera(name="depth", K=K, width=w, height=h)
    depth = (rng.random((h, w)) * 900 + 300).astype(np.uint16)  # millimetres
    depth[rng.random((h, w)) < 0.2] = 0
    rgb = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    obs = depth_to_cloud(depth, cam, rgb=rgb, depth_scale=0.001, max_depth=1.1)
    keep = (depth > 0) & (depth * 0.001 <= 1.1)
    assert len(obs.cloud) == keep.sum() and obs.meta["n_invalid"] == h * w - keep.sum()
    assert obs.meta["organized_shape"] == [h, w]
    idx = obs.cloud_fields["index"]
    np.testing.assert_array_equal(idx, np.flatnonzero(keep))
    v, u = np.divmod(idx, w)
    uvw = obs.cloud @ K.T
    np.testing.assert_allclose(uvw[:, 0] / uvw[:, 2], u, atol=1e-9)
    np.testing.assert_allclose(uvw[:, 1] / uvw[:, 2], v, atol=1e-9)
    np.testing.assert_allclose(obs.cloud[:, 2], depth.ravel()[idx] * 0.001)
    np.testing.assert_array_equal(obs.cloud_fields["rgb"], rgb.reshape(-1, 3)[idx])
    assert obs.rig.cloud_frame == "depth"


def test_depth_to_cloud_with_distortion_and_nan():
    rng = np.random.default_rng(13)
    h, w = 30, 40
    K = np.array([[50.0, 0, 20], [0, 50.0, 15], [0, 0, 1]])
    dist = np.array([-0.2, 0.05, 0.001, -0.002, 0.0])
    cam = Camera(K=K, dist=dist, width=w, height=h)
    depth = rng.random((h, w)).astype(np.float32) + 0.5
    depth[0, :5] = np.nan
    obs = depth_to_cloud(depth, cam)
    assert len(obs.cloud) == h * w - 5
    v, u = np.divmod(obs.cloud_fields["index"], w)
    proj, _ = cv2.projectPoints(obs.cloud, np.zeros(3), np.zeros(3), K, dist)
    np.testing.assert_allclose(proj.reshape(-1, 2), np.stack([u, v], 1), atol=1e-6)


def test_depth_to_cloud_errors():
    cam = Camera(K=np.diag([10.0, 10.0, 1.0]), width=8, height=6)
    with pytest.raises(InputError, match="is 8 x 6, the depth map is 7 x 6"):
        depth_to_cloud(np.ones((6, 7)), cam)
    with pytest.raises(InputError, match=r"expected an \(H, W\)"):
        depth_to_cloud(np.ones((6, 8, 2)), cam)
    with pytest.raises(InputError, match="rgb must be"):
        depth_to_cloud(np.ones((6, 8)), cam, rgb=np.zeros((6, 8, 3), np.float32))
    empty = depth_to_cloud(np.zeros((6, 8)), cam)
    assert empty.cloud.shape == (0, 3) and empty.meta["empty"]


# ------------------------------------------------------------------------------------------
# errors
# ------------------------------------------------------------------------------------------

GOOD_PLY = b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n" \
           b"property float z\nend_header\n1 2 3\n4 5 6\n"
GOOD_PCD = b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\n" \
           b"HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n1 2 3\n4 5 6\n"


def test_good_samples_read():
    assert read_cloud_bytes(GOOD_PLY).cloud.tolist() == [[1, 2, 3], [4, 5, 6]]
    assert read_cloud_bytes(GOOD_PCD).cloud.tolist() == [[1, 2, 3], [4, 5, 6]]


@pytest.mark.parametrize("old,new,match", [
    (b"format ascii 1.0", b"format utf8 1.0", "unknown format line"),
    (b"format ascii 1.0\n", b"", "expected a 'format"),
    (b"element vertex 2", b"element points 2", "expected an 'element vertex N'"),
    (b"property float x", b"property float w", "missing x"),
    (b"property float y", b"property half y", "unknown property type 'half'"),
    (b"element vertex 2", b"element vertex two", "expected an integer element count"),
    (b"element vertex 2", b"element vertex 3", "truncated"),
    (b"4 5 6", b"4 5 abc", "line 9: expected a number, found 'abc'"),
    (b"end_header", b"end_head", "expected an 'end_header' line"),
    (b"ply\n", b"plx\n", "expected a PLY file"),
    (b"property float z\n", b"property float z\nbogus line\n", "unknown header line 'bogus"),
])
def test_ply_errors(old, new, match):
    data = GOOD_PLY.replace(old, new, 1)
    with pytest.raises(InputError, match=match) as err:
        read_cloud_bytes(data, format="ply", name="bad.ply")
    assert str(err.value).startswith("bad.ply: ")


@pytest.mark.parametrize("old,new,match", [
    (b"POINTS 2", b"POINTS 3", r"POINTS 3 != WIDTH 2 x HEIGHT 1"),
    (b"DATA ascii\n", b"", "expected a 'DATA"),
    (b"DATA ascii", b"DATA zip", "expected 'DATA ascii|binary|binary_compressed'"),
    (b"TYPE F F F", b"TYPE F F Q", "expected TYPE F with SIZE 4/8"),
    (b"SIZE 4 4 4", b"SIZE 4 4", "SIZE: expected 3 values"),
    (b"FIELDS x y z", b"FIELDS x y q", "missing z"),
    (b"FIELDS x y z", b"FIELDS x y y", "appears twice"),
    (b"WIDTH 2", b"WIDTH -2", "non-negative"),
    (b"VIEWPOINT 0 0 0 1 0 0 0", b"VIEWPOINT 0 0 0", "VIEWPOINT: expected 7 numbers"),
    (b"4 5 6\n", b"", "truncated: expected 2 points x 3 values, found 3 values"),
    (b"4 5 6", b"4 5 six", "line 12: expected a number, found 'six'"),
    (b"HEIGHT 1\n", b"HEIGHT 1\nCOLOR 3\n", "unknown header line 'COLOR 3'"),
])
def test_pcd_errors(old, new, match):
    data = GOOD_PCD.replace(old, new, 1)
    with pytest.raises(InputError, match=match):
        read_cloud_bytes(data, format="pcd", name="bad.pcd")


def test_pcd_binary_truncated_and_compressed_corrupt():
    pts = np.random.default_rng(0).normal(size=(100, 3))
    data = encode_pcd(pts, encoding="binary")
    with pytest.raises(InputError, match="truncated: 100 points x 24 bytes = 2400 bytes"):
        read_cloud_bytes(data[:-1], format="pcd")
    data = encode_pcd(pts, encoding="binary_compressed")
    k = data.index(b"binary_compressed\n") + len(b"binary_compressed\n")
    cs, us = struct.unpack_from("<II", data, k)
    wrong_u = data[:k] + struct.pack("<II", cs, us + 8) + data[k + 8:]
    with pytest.raises(InputError, match="uncompressed size 2408 != 100 points x 24 bytes"):
        read_cloud_bytes(wrong_u, format="pcd")
    with pytest.raises(InputError, match="compressed block of"):
        read_cloud_bytes(data[:-3], format="pcd")
    # a stream that is shorter than announced (cut compressed size)
    short = data[:k] + struct.pack("<II", cs - 40, us) + data[k + 8:]
    with pytest.raises(InputError, match="corrupt LZF data"):
        read_cloud_bytes(short, format="pcd")


@pytest.mark.parametrize("stream,size,match", [
    (b"\x05abc", 6, "runs past the end"),
    (b"\x00a\x20\x05", 4, "points before the start"),
    (b"\x02abc\x20\x02", 4, "more than the 4 bytes"),
    (b"\x02abc", 9, "decodes to 3 bytes, 9 announced"),
    (b"\x02abc\xe0", 20, "ends inside a back-reference"),
    (b"\x00a", 10_000, "cannot decode to"),
])
def test_lzf_pure_decoder_errors(stream, size, match):
    with pytest.raises(_lzf.LZFError, match=match):
        _lzf.decompress_py(stream, size)


def test_lzf_pure_decoder_overlapping_copy_and_literal_compressor():
    # "ab" then copy 7 bytes from 2 back: ababababa
    assert _lzf.decompress_py(b"\x01ab\xa0\x01", 9) == b"ababababa"
    data = np.random.default_rng(1).integers(0, 256, 1000, dtype=np.uint8).tobytes()
    lit = _lzf.compress_literal(data)
    assert len(lit) == 1000 + 32
    assert _lzf.decompress_py(lit, 1000) == data == _lzf.decompress(lit, 1000)
    comp = _lzf.compress(data * 5)
    assert _lzf.decompress_py(comp, 5000) == data * 5


def test_huge_counts_fail_fast():
    cases = [
        (GOOD_PLY.replace(b"vertex 2", b"vertex 1000000000000"), "ply"),
        (encode_ply(np.zeros((2, 3))).replace(b"vertex 2", b"vertex 1000000000000"), "ply"),
        (GOOD_PCD.replace(b"WIDTH 2", b"WIDTH 1000000000000").replace(b"POINTS 2",
                                                                       b"POINTS 1000000000000"),
         "pcd"),
        (encode_pcd(np.zeros((2, 3))).replace(b"WIDTH 2", b"WIDTH 1000000000000").replace(
            b"POINTS 2", b"POINTS 1000000000000"), "pcd"),
        (GOOD_PCD.replace(b"COUNT 1 1 1", b"COUNT 1 1 1000000000000"), "pcd"),
    ]
    import tracemalloc

    for data, fmt in cases:
        # fast means nothing of the announced size is allocated (a timed bound failed under load)
        tracemalloc.start()
        try:
            with pytest.raises(InputError, match="truncated"):
                read_cloud_bytes(data, format=fmt)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert peak < 16 * 2 ** 20, (fmt, peak)
    # a binary_compressed header announcing 4 GB from a few bytes
    data = encode_pcd(np.zeros((2, 3), np.float32), encoding="binary_compressed",
                      points_dtype="float32")
    data = data.replace(b"WIDTH 2", b"WIDTH 357913941").replace(b"POINTS 2", b"POINTS 357913941")
    k = data.index(b"binary_compressed\n") + len(b"binary_compressed\n")
    cs = struct.unpack_from("<I", data, k)[0]
    data = data[:k] + struct.pack("<II", cs, 357913941 * 12) + data[k + 8:]
    with pytest.raises(InputError, match="cannot decode to"):
        read_cloud_bytes(data, format="pcd")


def test_file_errors(tmp_path):
    with pytest.raises(InputError, match="found nothing at this path"):
        read_cloud(tmp_path / "none.ply")
    with pytest.raises(InputError, match="found a folder"):
        read_cloud(tmp_path)
    (tmp_path / "empty.pcd").write_bytes(b"")
    with pytest.raises(InputError, match=r"empty.pcd: .*empty \(0-byte\) file"):
        read_cloud(tmp_path / "empty.pcd")
    (tmp_path / "c.xyz").write_bytes(b"1 2 3\n")
    with pytest.raises(InputError, match=r"unknown point-cloud extension '\.xyz'"):
        read_cloud(tmp_path / "c.xyz")
    (tmp_path / "c.dat").write_bytes(GOOD_PLY)  # unknown suffix, known magic
    assert len(read_cloud(tmp_path / "c.dat").cloud) == 2
    (tmp_path / "wrong.ply").write_bytes(GOOD_PCD)
    with pytest.raises(InputError, match="expected a PLY file starting with 'ply'"):
        read_cloud(tmp_path / "wrong.ply")
    with pytest.raises(InputError, match="unknown cloud format 'las'"):
        read_cloud_bytes(GOOD_PLY, format="las")


def test_zero_points_is_an_empty_cloud_with_a_warning():
    for data in (encode_ply(np.zeros((0, 3))), encode_pcd(np.zeros((0, 3))),
                 encode_pcd(np.zeros((0, 3)), encoding="binary_compressed"),
                 encode_ply(np.zeros((0, 3)), encoding="ascii")):
        obs = read_cloud_bytes(data)
        assert obs.cloud.shape == (0, 3) and obs.meta["empty"] is True
        assert obs.meta["warnings"] == ["the file holds no points"]
    obs = read_cloud_bytes(encode_pcd(np.full((4, 3), np.nan)))
    assert obs.cloud.shape == (0, 3) and obs.meta["n_invalid"] == 4
    assert "all 4 points are invalid" in obs.meta["warnings"][0]


def test_writer_errors_leave_nothing(tmp_path):
    target = tmp_path / "keep.ply"
    target.write_bytes(b"old")
    pts = np.zeros((3, 3))
    bad = [
        (dict(points=np.zeros((3, 2))), r"expected \(N, 3\) numeric points"),
        (dict(points=pts, fields={"rgb": np.full((3, 3), 300)}), "expected integers 0..255"),
        (dict(points=pts, fields={"big": np.array([0, 1, 2**40])}), "PLY has no 64-bit"),
        (dict(points=pts, fields={"label": np.zeros(4)}), r"expected \(3,\) or \(3, k\)"),
        (dict(points=pts, fields={"bad name": np.zeros(3)}), "field names must be"),
        (dict(points=pts, fields={"red": np.zeros(3, np.uint8),
                                  "rgb": np.zeros((3, 3), np.uint8)}), "would appear twice"),
        (dict(points=pts, encoding="utf8"), "encoding must be one of"),
    ]
    for kw, match in bad:
        with pytest.raises(InputError, match=match):
            write_ply(target, **kw)
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["keep.ply"]
    with pytest.raises(InputError, match="no 'index' field places them"):
        write_pcd(tmp_path / "o.pcd", np.zeros((5, 3)), organized_shape=(2, 3))
    with pytest.raises(InputError, match="unknown extension '.las'"):
        write_cloud(tmp_path / "x.las", pts)
    with pytest.raises(InputError, match="has no cloud"):
        write_cloud(tmp_path / "x.ply", Observation())


def test_int64_fields_fit_ply_as_int32():
    f = {"index": np.array([0, 5, 2**31 - 1], np.int64)}
    obs = read_cloud_bytes(encode_ply(np.zeros((3, 3)), f))
    assert obs.cloud_fields["index"].dtype == np.int32
    assert obs.cloud_fields["index"].tolist() == [0, 5, 2**31 - 1]


def test_describe_cloud():
    pts = np.array([[0, 1, 2], [3, -1, 5], [np.nan, 0, 0]], float)
    obs = read_cloud_bytes(encode_pcd(pts, {"label": np.array([1, 2, 3], np.int32)}),
                           name="d.pcd")
    d = describe_cloud(obs)
    assert d["count"] == 2 and d["n_invalid"] == 1
    assert d["bounds"] == {"min": [0, -1, 2], "max": [3, 1, 5]}
    assert d["fields"] == {"label": {"dtype": "int32", "shape": [2]}}
    assert d["format"] == "pcd" and d["encoding"] == "binary" and d["organized_shape"] is None
    assert d["source"] == {"cloud": "d.pcd"}
    assert describe_cloud(read_cloud_bytes(encode_ply(np.zeros((0, 3)))))["bounds"] is None
    with pytest.raises(InputError, match="expected an Observation with a cloud"):
        describe_cloud(Observation())


def test_module_doctest():
    result = doctest.testmod(clouds, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0


@pytest.mark.parametrize("uniform", [True, False])
def test_ply_vertex_element_with_a_list_property(uniform):
    rng = np.random.default_rng(21)
    verts = rng.normal(size=(4, 3)).astype(np.float32)
    lens = [2, 2, 2, 2] if uniform else [2, 0, 3, 1]
    head = (b"ply\r\nformat binary_little_endian 1.0\r\nelement vertex 4\r\nproperty float x\r\n"
            b"property list uchar float tex\r\nproperty float y\r\nproperty float z\r\n"
            b"property uint label\r\nend_header\r\n")
    body = b"".join(struct.pack("<fB" + "f" * n + "ffI", v[0], n, *range(n), v[1], v[2], i)
                    for i, (v, n) in enumerate(zip(verts, lens, strict=True)))
    obs = read_cloud_bytes(head + body, format="ply")
    np.testing.assert_array_equal(obs.cloud, verts.astype(np.float64))
    assert obs.cloud_fields == {"label": obs.cloud_fields["label"]}
    assert obs.cloud_fields["label"].tolist() == [0, 1, 2, 3]
    # the same in ascii
    head_a = head.replace(b"binary_little_endian", b"ascii")
    rows = "".join(f"{v[0]!r} {n} {' '.join(str(k) for k in range(n))} {v[1]!r} {v[2]!r} {i}\n"
                   for i, (v, n) in enumerate(zip(verts.tolist(), lens, strict=True)))
    obs = read_cloud_bytes(head_a + rows.encode(), format="ply")
    np.testing.assert_array_equal(obs.cloud, verts.astype(np.float64))
    assert obs.cloud_fields["label"].tolist() == [0, 1, 2, 3]


def test_depth_to_cloud_agrees_with_geometry_unproject():
    geometry = pytest.importorskip("reclaim.geometry.camera")
    rng = np.random.default_rng(31)
    h, w = 20, 30
    K = np.array([[40.0, 0.3, 14.2], [0, 41.0, 9.8], [0, 0, 1]])
    cam = Camera(K=K, dist=np.array([0.1, -0.02, 0.001, 0.002, 0.0]), width=w, height=h)
    depth = rng.random((h, w)) + 0.2
    obs = depth_to_cloud(depth, cam)
    v, u = np.divmod(obs.cloud_fields["index"], w)
    ref = geometry.PinholeCamera.from_camera(cam).unproject(np.stack([u, v], 1).astype(float),
                                                            depth.ravel())
    np.testing.assert_allclose(obs.cloud, ref, atol=1e-9)
