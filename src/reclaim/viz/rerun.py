"""``scene.rrd`` for the Rerun viewer (needs ``rerun-sdk``, the ``viz`` extra).

Logged entities: ``image`` (the photo) with ``image/components`` (instance masks as a segmentation
image, boxes with labels), ``image/screws`` (circles as boxes labelled with the head type) and
``image/wires`` (polylines, cut points); in 3-D, ``world/cloud`` (the point cloud), ``world/gaps/*``
(hull meshes and centres) and ``world/screws`` (head centres) in the frame the report's 3-D
coordinates use. Open with ``rerun scene.rrd``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..scene import Observation, SceneReport

__all__ = ["write_rrd"]


def write_rrd(path: str | Path, report: SceneReport, *, observation: Observation | None = None,
              rgb: np.ndarray | None = None) -> bool:
    """Write the report (and the observation's image and cloud) as a Rerun recording.

    Returns:
        False when ``rerun-sdk`` is not installed (nothing written), True otherwise.
    """
    try:
        import rerun as rr
    except ImportError:
        return False
    from ..io._atomic import atomic_path

    s = report.scene
    rec = rr.RecordingStream("reclaim", make_default=False)
    with atomic_path(Path(path)) as tmp:
        rec.save(str(tmp))
        if rgb is not None:
            rec.log("image", rr.Image(np.ascontiguousarray(rgb[..., :3])))
        if len(s.components):
            if rgb is not None:
                seg = np.zeros(rgb.shape[:2], np.uint16)
                for k, c in enumerate(s.components):
                    if c.mask is not None and c.mask.shape == seg.shape:
                        seg[c.mask] = k + 1
                rec.log("image/components/masks", rr.SegmentationImage(seg))
            b = np.array([c.bbox_xyxy for c in s.components], float)
            rec.log("image/components", rr.Boxes2D(array=b, array_format=rr.Box2DFormat.XYXY,
                                                   labels=[f"{c.id} {c.label}" for c in s.components]))
        screws = [x for x in s.screws if x.label == "screw"]
        if screws:
            rec.log("image/screws", rr.Boxes2D(centers=[x.center_xy for x in screws],
                                               half_sizes=[[x.radius_px, x.radius_px] for x in screws],
                                               labels=[f"{x.id} {x.head_type or ''}" for x in screws]))
            w = [x.world_xyz for x in screws if x.world_xyz is not None]
            if w:
                rec.log("world/screws", rr.Points3D(np.array(w), radii=0.002,
                                                    labels=[x.id for x in screws if x.world_xyz is not None]))
        for wire in s.wires:
            if wire.polylines:
                rec.log(f"image/wires/{wire.id}", rr.LineStrips2D([np.asarray(p) for p in wire.polylines]))
            if len(wire.cut_points_xy):
                rec.log(f"image/wires/{wire.id}/cuts", rr.Points2D(wire.cut_points_xy, radii=4.0))
        if observation is not None and observation.cloud is not None:
            col = observation.cloud_fields.get("rgb") if observation.cloud_fields else None
            rec.log("world/cloud", rr.Points3D(observation.cloud, colors=col, radii=0.0004))
        for g in s.gaps:
            if g.hull_vertices is not None and g.hull_faces is not None and len(g.hull_faces):
                rec.log(f"world/gaps/{g.id}", rr.Mesh3D(vertex_positions=g.hull_vertices,
                                                        triangle_indices=g.hull_faces))
            rec.log(f"world/gaps/{g.id}/centre", rr.Points3D([g.center_xyz], radii=0.002,
                                                             labels=[f"{g.id} {g.volume_cm3:.2f} cm3"]))
        rec.flush()
        rec.disconnect()
    return True
