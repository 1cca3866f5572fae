"""Write rendered samples to disk for every consumer, streaming with bounded memory.

Layout of an output folder (``name`` = ``hdd_000042``)::

    images/name.jpg              the RGB image (JPEG q95; the render already went through JPEG)
    depth/name.png, name.npy     depth: 16-bit PNG in millimetres (0 = no reading) and float32 metres
    masks/name.png               16-bit instance map: value k = truth component k-1, 0 = none
    clouds/name.ply              the point cloud with colours (metres, camera frame)
    calibration/name.yaml        the rig (intrinsics, world <- camera) as OpenCV YAML
    truth/name.json              the truth Scene (reclaim.scene/1)
    crops/<class>/name_<id>.png  screw-candidate crops: 'artefact' and the 12 head types
    annotations/coco.json        COCO instances of all samples (components; screws by head type)
    annotations/via.json         the same as a VIA 2.x project
    index.json                   what was written (written last)

Every file goes to a temporary name first and is renamed into place. Per sample only the
compressed COCO/VIA entries stay in memory; images, masks and clouds are written and dropped.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..components.taxonomy import GPU_CLASSES
from ..errors import InputError
from ..io._atomic import atomic_path, atomic_write
from ..scene import Observation, Scene
from .hdd import HDD_CLASSES
from .screwheads import HEAD_TYPE_NAMES

__all__ = ["SampleWriter", "CATEGORIES", "CROP_CLASSES", "instance_map", "screw_crop"]

#: COCO/VIA categories (id = index + 1): the drive classes, the head types, ``artefact``, then the
#: graphics-card classes the drives do not have (appended, so the earlier ids stay as they were)
CATEGORIES: tuple[str, ...] = HDD_CLASSES + HEAD_TYPE_NAMES + ("artefact",) + tuple(
    c for c in GPU_CLASSES if c not in HDD_CLASSES)
CROP_CLASSES: tuple[str, ...] = ("artefact",) + HEAD_TYPE_NAMES
_DIRS = ("images", "depth", "masks", "clouds", "calibration", "truth", "crops", "annotations")


def instance_map(truth: Scene) -> np.ndarray:
    """(H, W) uint16 map: k where truth component k-1 is visible, 0 elsewhere."""
    if truth.image_size is None:
        raise InputError("truth scene: expected an image_size, found None")
    out = np.zeros(truth.image_size, np.uint16)
    for k, c in enumerate(truth.components):
        if c.mask is not None:
            out[c.mask] = k + 1
    return out


def screw_crop(rgb: np.ndarray, center_xy: np.ndarray, radius_px: float, *, margin: float = 0.25) -> np.ndarray:
    """A square crop around a screw (``margin`` of the radius added on each side), padded at borders."""
    r = radius_px * (1.0 + margin)
    x0, y0 = int(math.floor(center_xy[0] - r)), int(math.floor(center_xy[1] - r))
    n = max(2, int(math.ceil(2 * r)))
    H, W = rgb.shape[:2]
    pad = max(0, -x0, -y0, x0 + n - W, y0 + n - H)
    src = cv2.copyMakeBorder(rgb, pad, pad, pad, pad, cv2.BORDER_REFLECT) if pad else rgb
    return np.ascontiguousarray(src[y0 + pad:y0 + pad + n, x0 + pad:x0 + pad + n])


class SampleWriter:
    """Writes samples one at a time; :meth:`close` writes the COCO/VIA files and the index.

    Args:
        out: output folder (created; must be empty of a previous index unless ``overwrite``).
        formats: which outputs to write, a subset of ``{"images", "depth", "masks", "clouds",
            "calibration", "truth", "crops", "coco", "via"}``; all by default.
        overwrite: allow writing into a folder that already holds an ``index.json``.

    Example:
        >>> import tempfile, numpy as np
        >>> from reclaim.synth.render import render_scene
        >>> with tempfile.TemporaryDirectory() as d:
        ...     with SampleWriter(d, formats={"images", "truth"}) as w:
        ...         obs, truth = render_scene(np.random.default_rng(0), size=(200, 150))
        ...         name = w.write(obs, truth)
        >>> name
        'hdd_000000'
    """

    ALL = frozenset({"images", "depth", "masks", "clouds", "calibration", "truth", "crops", "coco", "via"})

    def __init__(self, out: str | Path, *, formats: set[str] | frozenset[str] | None = None,
                 overwrite: bool = False) -> None:
        self.out = Path(out)
        fm = self.ALL if formats is None else frozenset(formats)
        bad = sorted(fm - self.ALL)
        if bad:
            raise InputError(f"formats: expected a subset of {sorted(self.ALL)}, found {bad}")
        self.formats = fm
        if self.out.exists() and not self.out.is_dir():
            raise InputError("expected an output folder, found a file", path=self.out)
        if (self.out / "index.json").exists() and not overwrite:
            raise InputError("the folder already holds a sample set (index.json); choose another or overwrite",
                             path=self.out)
        for d in _DIRS:
            (self.out / d).mkdir(parents=True, exist_ok=True)
        for c in CROP_CLASSES if "crops" in fm else ():
            (self.out / "crops" / c).mkdir(exist_ok=True)
        # COCO and VIA entries are spooled to disk one line per item and assembled at close: memory
        # stays flat however many samples are written
        self._spool = self.out / "annotations" / ".spool"
        self._spool.mkdir(parents=True, exist_ok=True)
        self._spools = {k: open(self._spool / f"{k}.jsonl", "w", encoding="utf-8")
                        for k in ("coco_images", "coco_anns", "via")}
        self._n_images = self._n_anns = 0
        self._names: list[str] = []
        self._counts: dict[str, int] = {}

    def __enter__(self) -> SampleWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()

    def write(self, obs: Observation, truth: Scene, *, name: str | None = None) -> str:
        """Write one sample; returns its name."""
        if obs.rgb is None:
            raise InputError("observation: expected an rgb image, found None")
        family = str(truth.metadata.get("family", "hdd"))
        name = name or f"{family}_{len(self._names):06d}"
        fname = f"images/{name}.jpg"
        o = self.out
        from ..io import write_image

        if "images" in self.formats:
            write_image(o / fname, obs.rgb, quality=95)
        if "depth" in self.formats and obs.depth is not None:
            mm = np.clip(np.nan_to_num(obs.depth, nan=0.0) * 1000.0 + 0.5, 0, 65535).astype(np.uint16)
            write_image(o / "depth" / f"{name}.png", mm)
            with atomic_path(o / "depth" / f"{name}.npy") as tmp:
                with open(tmp, "wb") as fh:
                    np.save(fh, obs.depth.astype(np.float32))
        if "masks" in self.formats:
            write_image(o / "masks" / f"{name}.png", instance_map(truth))
        if "clouds" in self.formats and obs.cloud is not None:
            from ..io import write_ply

            write_ply(o / "clouds" / f"{name}.ply", obs.cloud, dict(obs.cloud_fields))
        if "calibration" in self.formats and obs.rig is not None:
            from ..io import write_opencv_yaml

            write_opencv_yaml(o / "calibration" / f"{name}.yaml", obs.rig)
        scene = truth.replace(metadata={**truth.metadata, "file_name": fname})
        if "truth" in self.formats:
            atomic_write(o / "truth" / f"{name}.json", scene.to_json())
        if "crops" in self.formats:
            for s in truth.screws:
                cls = s.head_type if s.label == "screw" and s.head_type else "artefact"
                crop = screw_crop(obs.rgb, s.center_xy, s.radius_px)
                write_image(o / "crops" / cls / f"{name}_{s.id}.png", crop)
                self._counts[cls] = self._counts.get(cls, 0) + 1
        light = scene.replace(metadata={k: v for k, v in scene.metadata.items() if k not in ("rig", "layout")},
                              gaps=[])
        if "coco" in self.formats:
            from ..io.annotations import coco_json

            doc = coco_json({fname: light}, categories=list(CATEGORIES))
            iid = self._n_images + 1
            for im in doc["images"]:
                im["id"] = iid
                self._spools["coco_images"].write(json.dumps(im, allow_nan=False) + "\n")
                self._n_images += 1
            for ann in doc["annotations"]:
                self._n_anns += 1
                ann["id"] = self._n_anns
                ann["image_id"] = iid
                self._spools["coco_anns"].write(json.dumps(ann, allow_nan=False) + "\n")
        if "via" in self.formats:
            from ..io.annotations import via_json

            for key, entry in via_json({fname: light}, project=False).items():
                self._spools["via"].write(json.dumps([key, entry], allow_nan=False) + "\n")
        self._names.append(name)
        return name

    def _items(self, kind: str):
        """The spooled entries of ``kind``, one at a time."""
        with open(self._spool / f"{kind}.jsonl", encoding="utf-8") as fh:
            for line in fh:
                yield json.loads(line)

    def _stream_json(self, path: Path, head: dict[str, Any], lists: dict[str, Any]) -> None:
        """Write ``head`` plus, per key of ``lists``, a JSON array or object streamed from an iterator."""
        with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as fh:
            body = json.dumps(head, allow_nan=False)
            fh.write(body[:-1] + (", " if head else ""))
            for k, (key, (kind, items)) in enumerate(lists.items()):
                fh.write(("" if k == 0 else ", ") + json.dumps(key) + (": [" if kind == "list" else ": {"))
                for i, item in enumerate(items):
                    sep = "" if i == 0 else ", "
                    if kind == "list":
                        fh.write(sep + json.dumps(item, allow_nan=False))
                    else:
                        fh.write(sep + json.dumps(item[0]) + ": " + json.dumps(item[1], allow_nan=False))
                fh.write("]" if kind == "list" else "}")
            fh.write("}")

    def close(self) -> Path:
        """Write the COCO and VIA files and the index; returns the index path."""
        o = self.out
        for fh in self._spools.values():
            fh.close()
        if "coco" in self.formats:
            cats = [{"id": i + 1, "name": c, "supercategory": "screw" if c in HEAD_TYPE_NAMES else
                     ("artefact" if c == "artefact" else "component")} for i, c in enumerate(CATEGORIES)]
            self._stream_json(o / "annotations" / "coco.json",
                              {"info": {"description": "reclaim synthetic scenes"}, "licenses": [],
                               "categories": cats},
                              {"images": ("list", self._items("coco_images")),
                               "annotations": ("list", self._items("coco_anns"))})
        if "via" in self.formats:
            from ..io.annotations import via_json

            proj = via_json({}, project=True)
            proj.pop("_via_img_metadata", None)
            proj.pop("_via_image_id_list", None)
            labels = proj["_via_attributes"]["region"]["label"]["options"]
            labels.update({c: "" for c in CATEGORIES})
            self._stream_json(o / "annotations" / "via.json", proj,
                              {"_via_img_metadata": ("dict", self._items("via")),
                               "_via_image_id_list": ("list", (key for key, _ in self._items("via")))})
        for kind in self._spools:
            (self._spool / f"{kind}.jsonl").unlink(missing_ok=True)
        self._spool.rmdir()
        index = {"samples": self._names, "formats": sorted(self.formats), "crops": self._counts,
                 "categories": list(CATEGORIES)}
        return atomic_write(o / "index.json", json.dumps(index, indent=1))
