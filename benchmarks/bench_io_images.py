"""Image and annotation I/O at full size (4608x3288): read/write times, round-trip checks. One JSON line."""

import json
import os
import tempfile
import time

import cv2
import numpy as np

from reclaim.io.annotations import read_coco, read_via, write_coco, write_via
from reclaim.io.images import describe_image, read_image, read_image_size, write_image
from reclaim.scene import Component, Scene, Screw, Wire

d = tempfile.mkdtemp()
rng = np.random.default_rng(0)
H, W = 3288, 4608
yy, xx = np.mgrid[0:H, 0:W]
img = np.dstack([(xx // 7) % 256, (yy // 5) % 256, ((xx + yy) // 11) % 256]).astype(np.uint8)
img = cv2.GaussianBlur(img, (0, 0), 2) + rng.integers(0, 8, img.shape, dtype=np.uint8)


def med(f, n=3):
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return round(float(np.median(ts)), 4)


out = {"benchmark": "io", "image": f"{W}x{H}"}
for suf in (".png", ".jpg", ".tif"):
    p = os.path.join(d, "big" + suf)
    out["write" + suf + "_s"] = med(lambda p=p: write_image(p, img), 1)
    out["read" + suf + "_s"] = med(lambda p=p: read_image(p))
t0 = time.perf_counter()
[read_image_size(os.path.join(d, "big.jpg")) for _ in range(200)]
out["read_image_size_jpg_ms"] = round((time.perf_counter() - t0) / 200 * 1000, 3)
out["describe_png_s"] = med(lambda: describe_image(os.path.join(d, "big.png")))
# annotations: 2 full-size images x (8 components + 20 screws + 2 wires)
scenes = []
for i in range(2):
    comps = []
    for j in range(8):
        m = np.zeros((H, W), np.uint8)
        c = rng.uniform([500, 500], [W - 500, H - 500])
        r = rng.uniform(100, 450, 9)
        a = np.sort(rng.uniform(0, 2 * np.pi, 9))
        cv2.fillPoly(m, [np.round(np.stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a)], 1)).astype(np.int32)], 1)
        comps.append(Component.from_mask(m.astype(bool), id=f"component_{j}", label="pcb"))
    screws = [
        Screw(id=f"screw_{j}", label="screw", center_xy=rng.uniform(0, [W, H]), radius_px=20.0) for j in range(20)
    ]
    wm = np.zeros((H, W), np.uint8)
    cv2.line(wm, (100, 100), (4000, 3000), 1, 15)
    wires = [
        Wire(id="wire_0", label="wire", mask=wm.astype(bool), polylines=[np.array([[100.0, 100.0], [4000.0, 3000.0]])])
    ]
    scenes.append(
        Scene(
            components=comps,
            screws=screws,
            wires=wires,
            image_size=(H, W),
            metadata={"file_name": f"img{i}.jpg", "image_id": i + 1},
        )
    )
cp, vp = os.path.join(d, "a.json"), os.path.join(d, "v.json")
out["write_coco_s"] = med(lambda: write_coco(cp, scenes), 1)
out["read_coco_s"] = med(lambda: read_coco(cp), 1)
out["read_coco_no_masks_s"] = med(lambda: read_coco(cp, load_masks=False), 1)
out["coco_kb"] = os.path.getsize(cp) // 1024
out["write_via_s"] = med(lambda: write_via(vp, scenes), 1)
out["read_via_s"] = med(lambda: read_via(vp), 1)
out["via_kb"] = os.path.getsize(vp) // 1024
back = read_coco(cp)
out["coco_round_trip_equal"] = all(back.scenes[s.metadata["file_name"]] == s for s in scenes)
vb = read_via(vp)
out["via_masks_equal"] = all(
    np.array_equal(a.mask, b.mask)
    for s in scenes for a, b in zip(vb[s.metadata["file_name"]].components, s.components, strict=True)
)
out["annotations"] = sum(len(list(s.entities())) for s in scenes)
print(json.dumps(out))
