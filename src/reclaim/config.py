"""Configuration: one pydantic model per block, and :class:`EstimatorConfig` holding them all.

Every threshold the thesis tunes by hand is a field here, with its default and a one-line
description. Resolution order: defaults, then a YAML file, then overrides (``key=value`` on the
CLI, ``PATCH /config`` in the service). Unknown keys are refused with a "did you mean".

    >>> cfg = EstimatorConfig.from_dict({"gaps": {"dbscan_eps_m": 0.008}})
    >>> cfg.gaps.dbscan_eps_m
    0.008
    >>> cfg.with_overrides(["gaps.sor_k=50"]).gaps.sor_k
    50
"""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .errors import ConfigError, InputError

__all__ = [
    "BlockConfig",
    "ScrewConfig",
    "ComponentConfig",
    "WireConfig",
    "GapConfig",
    "StereoConfig",
    "CalibrationConfig",
    "BookkeepingConfig",
    "RelationsConfig",
    "LcdConfig",
    "EstimatorConfig",
    "load_config",
]


class BlockConfig(BaseModel):
    """Base of every block's configuration: strict keys, validated assignment."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=False)

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None, *, where: str = "config"):
        """Validate a (possibly nested) dict; unknown keys get a "did you mean"."""
        data = {} if data is None else data
        _check_keys(cls, data, where)
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            err = exc.errors()[0]
            loc = ".".join(str(p) for p in err["loc"])
            raise ConfigError(f"{where}.{loc}: {err['msg']} (found {err.get('input')!r})") from exc

    def to_dict(self) -> dict[str, Any]:
        return self.model_dump(mode="json")

    def with_overrides(self, items: list[str] | dict[str, Any], *, where: str = "override"):
        """A copy with ``"a.b=value"`` overrides applied (values parsed as YAML scalars)."""
        data = self.to_dict()
        pairs = items.items() if isinstance(items, dict) else [_split(i, where) for i in items]
        for key, value in pairs:
            node = data
            parts = key.split(".")
            for p in parts[:-1]:
                if not isinstance(node, dict) or p not in node:
                    _unknown(p, list(node) if isinstance(node, dict) else [], f"{where} {key}")
                node = node[p]
            if not isinstance(node, dict) or parts[-1] not in node:
                _unknown(parts[-1], list(node) if isinstance(node, dict) else [], f"{where} {key}")
            node[parts[-1]] = yaml.safe_load(value) if isinstance(value, str) else value
        return type(self).from_dict(data, where=where)

    @classmethod
    def describe(cls) -> list[tuple[str, Any, str]]:
        """(dotted key, default, description) for every field, nested models expanded."""
        out: list[tuple[str, Any, str]] = []
        inst = cls()
        for name, f in cls.model_fields.items():
            value = getattr(inst, name)
            if isinstance(value, BlockConfig):
                out.extend((f"{name}.{k}", v, d) for k, v, d in type(value).describe())
            else:
                out.append((name, value, f.description or ""))
        return out


#: longest image side (px) that the pixel thresholds of the relations, the bookkeeping and the wire
#: segments refer to
REFERENCE_PX = 1382


def reference_scale(image_size: tuple[int, int] | None, reference_px: int | None) -> float:
    """Image pixels per threshold pixel (1 when ``reference_px`` or the size is unknown).

    Thresholds are pixels of an image whose longest side is ``reference_px``, so a photo of the
    same framing at another resolution scales them.

        >>> reference_scale((3288, 4608), REFERENCE_PX) > 3.3, reference_scale((986, 1382), None)
        (True, 1.0)
    """
    if not reference_px or not image_size:
        return 1.0
    return max(image_size) / reference_px


def _split(item: str, where: str) -> tuple[str, str]:
    if "=" not in item:
        raise ConfigError(f"{where}: expected key=value, found {item!r}")
    k, v = item.split("=", 1)
    return k.strip(), v.strip()


def _unknown(key: str, known: list[str], where: str) -> None:
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.5)
    hint = f"; did you mean {close[0]!r}?" if close else f"; known keys: {', '.join(sorted(known))}"
    raise ConfigError(f"{where}: unknown key {key!r}{hint}")


def _check_keys(cls: type[BaseModel], data: Any, where: str) -> None:
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping, found {type(data).__name__}")
    fields = cls.model_fields
    for key, value in data.items():
        if key not in fields:
            _unknown(str(key), list(fields), where)
        ann = fields[key].annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel) and isinstance(value, dict):
            _check_keys(ann, value, f"{where}.{key}")


# ------------------------------------------------------------------------------------------
# blocks
# ------------------------------------------------------------------------------------------


class ScrewConfig(BlockConfig):
    """Screw candidates (Hough gradient), screw/artefact detector and head-type classifier."""

    enabled: bool = Field(True, description="run the screw block")
    hough_method: Literal["gradient", "gradient_alt"] = Field(
        "gradient_alt", description="OpenCV HOUGH_GRADIENT_ALT (default: 97% recall on renders) or HOUGH_GRADIENT")
    dp: float = Field(
        2.0, gt=0, description="inverse accumulator resolution (cv2.HoughCircles dp); 2: centres on a 2 px grid "
        "of the working image, which the classifier's regression refines, ~40% less Hough time than 1 and the same "
        "AP (docs/screws.md, session 22)")
    min_dist_px: float = Field(20.0, gt=0, description="minimum distance between circle centres (px at the working scale)")
    param1: float | None = Field(None, gt=0, description="Canny high threshold; None: 100 (gradient), 150 (ALT)")
    param2: float | None = Field(
        None, gt=0, description="accumulator votes (gradient; None: 30) or circle perfectness 0..1 (ALT; None: 0.7)")
    min_radius_px: int = Field(8, ge=0, description="smallest head radius (px at the working scale), unless given in mm")
    max_radius_px: int = Field(80, ge=0, description="largest head radius (px at the working scale), unless in mm")
    min_radius_mm: float | None = Field(None, gt=0, description="smallest head radius in mm (uses the calibration)")
    max_radius_mm: float | None = Field(None, gt=0, description="largest head radius in mm (uses the calibration)")
    work_width_px: int = Field(1600, gt=0, description="widest image the Hough runs at (the photo is scaled down)")
    work_mm_per_px: float | None = Field(
        0.11, gt=0, description="with a known image scale, the Hough runs at this many mm per pixel (None: width)")
    max_candidates: int = Field(400, gt=0, description="at most this many Hough circles per image")
    blur_ksize: int = Field(5, ge=1, description="median blur kernel before Hough (odd)")
    roi_xyxy: list[float] | None = Field(None, description="device region [x0, y0, x1, y1] px; None = whole image")
    auto_roi: bool = Field(
        False, description="find the device region automatically when roi_xyxy is None (off by default: on "
        "renders it cuts screws off in 1 drive of 25)")
    weights: list[str] | None = Field(
        None, description="weights files of the classifier ensemble's members; None = the shipped model")
    ensemble_weights: list[float] | None = Field(
        None, description="weight of each ensemble member (the thesis: [1.2, 0.8]); None = equal")
    detector_threshold: float | None = Field(
        None, ge=0, le=1, description="weighted-mean screw score above which a candidate is a screw; "
        "None = the threshold chosen on validation data (model card)")
    track_threshold: float = Field(
        0.9, ge=0, le=1, description="hysteresis: a candidate at the place of a screw of the session's previous look "
        "(within the bookkeeping window) stays a screw from this score on, below the detector threshold a new screw "
        "needs, so a screw scoring near the threshold does not come and go between looks; the target of the action "
        "given with the look is not tracked (the look tells whether it is gone); 1 = off")
    type_threshold: float = Field(0.0, ge=0, le=1, description="minimum head-type confidence to report a type")
    type_views: int = Field(
        8, ge=1, le=8, description="head type from this many views of each accepted screw's refined crop (quarter "
        "turns, then mirrored), probabilities averaged, for the heads whose type the crop as it is gives with a "
        "confidence under type_views_below; 1 = the crop as it is")
    type_views_below: float = Field(
        0.9, ge=0, le=1, description="type_views are read for the heads whose single-crop type confidence is "
        "under this (1 = every head)")
    type_views_settled: bool = Field(
        True, description="no type_views for a head whose joint already settles its type: at least two other heads "
        "of its size (type_consensus_size) read with a confidence of at least type_views_below, two thirds of them "
        "agreeing, and the head read as their type or following it by the type consensus")
    type_consensus_below: float = Field(
        0.8, ge=0, le=1, description="a head read with a confidence under this takes the type that the confident "
        "heads (at least this confident) of its size share, where its own probability for that type is at least "
        "type_consensus_share: the screws of one joint are one type (0 = off)")
    type_consensus_size: float = Field(
        0.08, ge=0, description="type consensus: heads whose radii (mm) differ by at most this share are of one size "
        "(the screws of one joint are one size; 0.15 let other joints' heads vote)")
    type_consensus_share: float = Field(
        0.2, ge=0, le=1, description="type consensus: the uncertain head's own probability for the shared type must "
        "be at least this")
    type_classifier: bool = Field(
        True, description="with a known image scale, name the head type with the fixed-scale type classifier "
        "(crops of the same size in mm around each accepted screw's refined centre); off, or without a scale, "
        "the candidate classifier's type")
    type_weights: str | list[str] | None = Field(
        None, description="fixed-scale head-type classifier weights, one file or several read together (the "
        "weighted mean of their probabilities); None = the shipped one (screw_types) when present")
    type_ensemble_weights: list[float] | None = Field(
        None, description="weight of each head-type classifier of type_weights; None = equal")
    head_height_mm: float = Field(
        20.0, ge=0, le=500, description="height of the screw heads above the table assumed for their scale when "
        "the scale comes from the rig and no depth map or cloud gives each head's own (a 3.5-inch drive's heads "
        "stand 10-30 mm up); a scale given by hand (--mm-per-px) is taken as the heads' own")
    hole_depth_mm: float | None = Field(
        2.0, gt=0, description="with a depth map or cloud, an accepted screw whose inside lies more than this below "
        "the ring around it (mm) is an empty threaded hole, not a screw: heads sit on their part or stand above it "
        "(-1.5 to +2 mm on rendered drives), empty holes go down (88 % more than 2 mm); None = off")
    refine_passes: int = Field(
        2, ge=1, le=4, description="classifier passes: later ones re-crop accepted screws on their refined circles")
    classify_mm_per_px: float | None = Field(
        None, ge=0, description="image scale (mm per px) the candidate classifier sees: a photo of a finer scale "
        "(1.5 x finer or more) is shrunk by the whole factor nearest to the ratio for the candidate crops, as the "
        "classifier was trained on crops of renders at 0.09-0.18 mm per px (at 4608 x 3288, 0.04, a sharp empty "
        "hole's thread glints read as a screw's recess); head types are still read at the photo's own resolution; "
        "None = the model card's input.mm_per_px, 0 = never")
    rescore_from: float = Field(
        0.05, ge=0, le=1, description="a candidate below the detector threshold that scores at least this is scored "
        "again on its refined circle, and that score decides (a candidate circle off its head, e.g. Hough on a "
        "clamp's pocket, gives a crop the classifier doubts); 1 = off")
    candidates: Literal["hough", "heatmap", "fused"] = Field(
        "fused", description="candidate source: Hough circles, the learned centre heatmap, or both (fused, the "
        "default; without heatmap weights in the install, Hough alone)")
    heatmap_weights: str | None = Field(None, description="centre-heatmap weights file; None = shipped")
    heatmap_threshold: float | None = Field(
        None, ge=0, le=1, description="heatmap peak threshold; None = the model card's")


class ComponentConfig(BlockConfig):
    """Component instance segmentation (Mask R-CNN on EfficientNet-Lite FPN)."""

    enabled: bool = Field(True, description="run the component block")
    family: Literal["hdd", "gpu", "auto"] = Field(
        "hdd", description="device family: keep only its taxonomy classes ('auto' keeps every class of the model)")
    score_threshold: float = Field(0.5, ge=0, le=1, description="minimum detection score")
    mask_threshold: float | None = Field(
        None, ge=0, le=1, description="mask probability threshold (pasted at full res) for every class; None = the "
        "model card's per-class mask_thresholds (chosen on validation renders), 0.5 for a class it does not list")
    internal_size: int = Field(576, ge=64, le=2048,
                               description="longest side the network sees (px); masks are pasted back at full res")
    round_parts: list[str] = Field(
        ["platter", "platters_clamp"], description="classes whose outline is a disc (an ellipse in the photo): their "
        "mask pixels outside the ellipse fitted to the mask's outer rim are dropped (the upsampled 28x28 mask bleeds "
        "a few pixels over the edge); [] = off")
    one_spindle: list[str] = Field(
        ["platters_clamp", "spindle_hub"], description="classes of a drive's one spindle: of their detections, only "
        "one of each class is kept, at the place with the most support (a clamp and a hub on one axis, inside the "
        "platter's outline); the others are taken for something round elsewhere (the actuator's pivot bearing); "
        "[] = off")
    tile: bool = Field(False, description="also look at a 2x2 grid of overlapping tiles (small parts; ~5x slower)")
    max_detections: int = Field(100, gt=0, description="at most this many instances")
    weights: str | None = Field(None, description="weights file; None = shipped")


class WireConfig(BlockConfig):
    """Wire segmentation (UNet) and wire segments / cut points."""

    enabled: bool = Field(True, description="run the wire block")
    work_long_side: int | None = Field(
        None, ge=32, description="working scale: the image is resized so its longer side has this many pixels; "
        "None = the scale the model was trained at (its card's input.work_long_side, else 640)")
    work_scale: float | None = Field(
        None, gt=0, description="explicit resize factor to the working scale (overrides work_long_side)")
    tile_size: int = Field(
        1024, ge=64, description="tile side at the working scale (px; padded to a multiple of 32); a working image "
        "up to this size is one tile")
    tile_overlap: int = Field(64, ge=0, description="overlap between tiles, blended without seams (px)")
    threshold: float = Field(0.5, ge=0, le=1, description="wire probability threshold")
    min_segment_px: int = Field(200, ge=0, description="smallest wire segment kept (pixels; an area)")
    cut_clearance_px: float = Field(40.0, ge=0, description="cut points keep this far from ends, crossings, part edges (px)")
    min_segment_score: float = Field(
        0.75, ge=0, le=1, description="smallest mean wire probability of a segment kept (false segments on drives "
        "score 0.6-0.8, wires 0.86-0.97 (10th-90th percentile); chosen on validation scenes)")
    reference_px: int | None = Field(REFERENCE_PX, gt=0, description="min_segment_px and cut_clearance_px are pixels of an image with this longest side; other sizes scale them (the area by the square; None: pixels of the image itself)")
    max_cut_points: int = Field(3, ge=0, description="most cut points suggested per wire segment")
    weights: str | None = Field(None, description="weights file; None = shipped")


class GapConfig(BlockConfig):
    """Gap detection in point clouds: the thesis' six stages."""

    enabled: bool = Field(True, description="run the gap block")
    roi: list[float] | None = Field(None, description="passthrough [x0, x1, y0, y1, z0, z1] (m); None = automatic")
    auto_roi: bool = Field(True, description="find the device footprint automatically when roi is None")
    rig_table: bool = Field(
        True, description="automatic ROI of a calibrated observation: the table is the rig's world plane z = 0 "
        "(the device is what stands above it); False = find the table in the cloud's depths")
    voxel_size_m: float | None = Field(
        0.001, gt=0, description="working voxel size (m): SOR, threshold and clustering run on voxel centroids, "
        "every input point keeps its voxel's label; None = every point (slow on dense clouds)")
    sor_k: int = Field(150, ge=1, description="statistical outlier removal: neighbours (thesis 150)")
    sor_alpha: float = Field(1.0, ge=0, description="SOR: drop points beyond mean + alpha * std")
    depth_axis: Literal["x", "y", "z", "-x", "-y", "-z"] = Field(
        "z", description="axis along which depth grows: 'z' for a camera frame, '-z' for a z-up frame")
    threshold: Literal["otsu", "minimum", "li", "yen"] | float = Field(
        "otsu", description="surface/gap depth threshold: method or a fixed coordinate on the depth axis (m)")
    threshold_bins: int = Field(256, ge=8, description="bins of the depth histogram (thesis 256)")
    min_threshold_depth_m: float = Field(
        0.001, ge=0, description="an automatic threshold lies at least this far below the surface (m)")
    min_gap_depth_m: float = Field(
        0.0015, ge=0, description="gap points must lie this far below the surface on average, and a gap this "
        "deep, else 'no gaps' (lid on, backside up)")
    hysteresis: bool = Field(
        True, description="grow each gap from its points below the threshold to the connected points below "
        "the noise floor (surface + max(min_threshold_depth_m, 4 sigma)); False = the thesis' single threshold")
    median_depth: bool = Field(
        True, description="threshold the median depth of each point's SOR neighbours, not its own (noise, "
        "reflections); False = the thesis' per-point depth")
    level_surface: bool = Field(True, description="fit a plane to the device rim and measure depth from it (tilt)")
    surface: Literal["plane", "local", "auto"] = Field(
        "auto", description="depth measured from the rim plane (the thesis), from the local surface (the closing "
        "of the top envelope: multi-level devices), or auto: local when the plane makes one gap of the interior")
    local_surface_radius_m: float = Field(
        0.008, gt=0, description="local surface: radius of the closing disc (cavities up to ~2x as wide are gaps)")
    level_area_cm2: float = Field(
        20.0, gt=0, description="surface auto: a plane-surface gap with a larger opening (cm2) is a lower level "
        "of a multi-level device (a platter below the rim), so the local surface is used")
    local_surface_median_cells: int = Field(
        5, ge=1, description="local surface: median filter (cells of voxel_size_m) over the top envelope before "
        "the closing, so that depth speckle (mirror platters) does not lift it; 1 = none")
    local_min_volume_cm3: float = Field(
        2.0, ge=0, description="local surface: smallest gap kept (inside corners the disc cannot reach make "
        "slivers of up to ~2 cm3)")
    local_small_volume_cm3: float = Field(
        0.3, ge=0, description="local surface: a gap between this and local_min_volume_cm3 is kept when its opening "
        "is at least local_small_opening_cm2 (the renderer's truth keeps cavities from 0.3 cm3)")
    local_small_opening_cm2: float = Field(
        1.0, ge=0, description="local surface: the opening (cm2) a gap under local_min_volume_cm3 needs: the closing "
        "disc's corner slivers open 0.3-0.6 cm2 in a box-shaped emptied bay (the thesis-like clouds of "
        "reclaim.synth.clouds)")
    local_small_mean_depth_m: float = Field(
        0.002, ge=0, description="local surface: and its volume over its opening (its mean depth, m) at least this "
        "(the truth's cavities are 2 mm below the closed surface; a mirror platter's depth noise makes wide dips "
        "1-1.5 mm deep on average)")
    min_mean_depth_m: float = Field(
        0.0015, ge=0, description="every gap: its volume over its opening's area (its mean depth, m) at least "
        "this, the bimodality test's min_gap_depth_m for each gap; shallower dips are depth noise on flat "
        "reflective metal or a board's dents (the backs of drives lying PCB side up); 0 = off")
    pocket_opening_cm2: float | None = Field(
        0.3, ge=0, description="in the StateEstimator (with components and relations): a small gap "
        "(local_small_volume_cm3 to local_min_volume_cm3, local surface) whose opening is from this up to "
        "local_small_opening_cm2 is a pocket, kept only where it lies between two parts (a gap_between); elsewhere "
        "(an empty bay's corners, wall shadows) it is dropped. The detector alone keeps openings from "
        "local_small_opening_cm2 only; None = off. 0.5 until session 25; with walls drawn the renders' "
        "pockets of 0.3-0.5 cm2 come out clean (the renderer truth keeps footprints from 0.275 cm2)")
    local_min_opening_piece: float = Field(
        0.5, ge=0, le=1, description="local surface, grid regions: drop a gap whose opening's largest connected piece "
        "holds less than this share of it (an opening scattered in pieces: wall shadows and noise beside an empty "
        "bay's walls)")
    local_max_volume_cm3: float = Field(
        150.0, gt=0, description="local surface: largest gap kept (the closing bridges only narrow cavities, so a "
        "large one is a long moat, e.g. around a platter, not the whole interior)")
    surface_band_m: float = Field(0.005, gt=0, description="width of the rim band that gives the surface plane (m)")
    surface_near_share: float = Field(
        0.2, gt=0, description="surface plane: refit from the band's nearer level when this share of the band lies "
        "clearly above the first fit (a rim 2-3 mm wide, the floor inside it in the band); above 1 = off")
    roi_margin_m: float = Field(0.002, ge=0, description="automatic ROI: shrink the device footprint by this (m)")
    clustering: Literal["dbscan", "hdbscan", "kmeans", "grid"] = Field(
        "dbscan", description="clustering of gap points (the plane surface; the thesis' DBSCAN)")
    local_clustering: Literal["dbscan", "hdbscan", "kmeans", "grid", "same"] = Field(
        "grid", description="clustering against the local surface: grid = connected regions of the voxel grid "
        "(the cavities of the height map, split at necks one cell wide); same = as clustering")
    grid_core_cells: int = Field(
        6, ge=1, le=9, description="grid clustering: occupied cells of a 3x3 block that make a core (1 = plain "
        "8-connectivity; 6 cuts necks one cell wide)")
    dbscan_eps_m: float = Field(0.006, gt=0, description="DBSCAN eps (m; thesis 6 mm)")
    cluster_depth_scale: float = Field(
        0.0, ge=0, description="scale of the depth coordinate in the clustering: 0 = in the plane (a void that "
        "steps down stays one gap), 1 = the thesis' 3-D clustering")
    dbscan_min_samples: int = Field(10, ge=1, description="DBSCAN core-point neighbours")
    hdbscan_min_cluster_size: int = Field(15, ge=2, description="HDBSCAN minimum cluster size (thesis 15)")
    kmeans_k: int = Field(4, ge=1, description="k-means clusters")
    volume_method: Literal["auto", "hull", "integrated"] = Field(
        "auto", description="hull = thesis correction; integrated = depth below the surface over the opening")
    min_volume_cm3: float = Field(0.1, ge=0, description="volume filter lower bound (thesis 0.1)")
    max_volume_cm3: float = Field(50.0, gt=0, description="volume filter upper bound (thesis 50)")
    grid_cell_m: float = Field(0.001, gt=0, description="integrated volume: cell of the depth raster (m)")
    min_points: int = Field(10, ge=1, description="clouds (after the ROI) with fewer points give no gaps")
    match_distance_m: float = Field(0.025, gt=0, description="evaluation: centre distance for a match (thesis 25 mm)")


class StereoConfig(BlockConfig):
    """Semi-global block matching (OpenCV StereoSGBM) for a rectified pair."""

    min_disparity: int = Field(0, description="smallest disparity (px)")
    num_disparities: int = Field(128, gt=0, multiple_of=16, description="disparity range (px, multiple of 16)")
    block_size: int = Field(5, ge=1, description="matched block size (odd)")
    uniqueness_ratio: int = Field(10, ge=0, description="margin in % by which the best cost must win")
    speckle_window_size: int = Field(100, ge=0, description="speckle filter window (0 = off)")
    speckle_range: int = Field(32, ge=0, description="speckle filter disparity range")
    disp12_max_diff: int = Field(1, description="left-right consistency check (px; -1 = off)")
    mode: Literal["sgbm", "hh", "sgbm_3way", "hh4"] = Field("sgbm_3way", description="OpenCV SGBM mode")


class CalibrationConfig(BlockConfig):
    """Chessboard calibration and the rig's table angles."""

    board: tuple[int, int] = Field((9, 6), description="inner corners (columns, rows)")
    square_m: float = Field(0.025, gt=0, description="chessboard square size (m)")
    subpix_window: int = Field(11, ge=3, description="cornerSubPix window half-size (px)")
    fix_aspect_ratio: bool = Field(False, description="keep fx = fy")
    zero_tangent: bool = Field(False, description="fix p1 = p2 = 0")
    mono_table_angle_deg: float = Field(0.0, description="table angle of the monocular view")
    stereo_table_angle_deg: float = Field(45.0, description="table angle of the stereo view (thesis 45)")


class BookkeepingConfig(BlockConfig):
    """Comparison of each report with the previous one."""

    enabled: bool = Field(True, description="keep book of changes")
    move_margin_m: float = Field(
        0.003, ge=0, description="a part moved if its centre shifted more (m; the found masks' shift is within "
        "about 1 mm of the truth's on rendered drives, a part that stayed measures under 0.5 mm)")
    move_margin_px: float = Field(15.0, ge=0, description="the same in pixels when no world frame is known")
    match_iou: float = Field(0.3, ge=0, le=1, description="minimum mask IoU to match a part between looks")
    window_s: float = Field(300.0, ge=0, description="compare with the previous look if taken within this (s); else new primary frame")
    max_match_px: float = Field(80.0, ge=0, description="entities further apart than this are never the same one (px)")
    reference_px: int | None = Field(REFERENCE_PX, gt=0, description="move_margin_px and max_match_px are pixels of an image with this longest side; other sizes scale them (None: pixels of the image itself)")
    max_match_m: float = Field(0.03, ge=0, description="the same in metres, for entities with 3-D centres only (gaps)")
    gap_move_margin_m: float = Field(0.01, ge=0, description="a gap moved if its centre shifted more (m; a cavity's outline, and so its centre, varies more between looks than a part's)")
    same_overlap: float = Field(0.5, ge=0, le=1, description="two gaps whose openings, or two wires whose masks, overlap this much (share of the smaller) are the same one, not moved; a gap whose opening overlaps one of the other look's this much is a piece of a cavity found in other pieces there, not added, removed or moved")
    gap_change_min_cm3: float = Field(5.0, ge=0, description="gaps smaller than this are not reported added or removed (a cavity near the detector's 2 cm3 cut-off comes and goes between looks)")
    stay_share: float = Field(0.9, ge=0, le=1, description="a part has not moved when this share of its view, both ways, is where it was or under a part above it")
    screw_needs_reveal: bool = Field(
        True, description="a screw is 'added' only where a part of the previous look that covered it was removed "
        "or moved (a screw found at a place that was in view and where no part changed is one the previous look "
        "missed: it gets an id but is not a change)")
    screw_needs_cause: bool = Field(
        True, description="with an action given, a screw of the previous look not found again is 'removed' only if "
        "something could have removed it: an unscrew action, the part under its head removed or moved, or a part "
        "added or moved over it; else it is 'unseen' (the detector missed it), which is no change")
    screw_match_radii: float = Field(2.0, gt=0, description="screws further apart than this many head radii are two screws (after the shift of the part they fasten)")


class RelationsConfig(BlockConfig):
    """Geometric rules of the predicates."""

    enabled: bool = Field(True, description="derive predicates and affordances")
    next_to_px: float = Field(20.0, ge=0, description="next_to: masks closer than this (px)")
    fastens_margin_px: float = Field(5.0, ge=0, description="screw_fastens: width of the ring around the head (px)")
    fastens_share: float = Field(
        0.25, ge=0, le=1, description="screw_fastens: the parts covering at least this share of the ring around the "
        "head are the screw's candidates; of them, the one lying on the others (the smallest convex outline)")
    fastens_fallback_share: float = Field(
        0.1, ge=0, le=1, description="screw_fastens: where no part covers fastens_share of the ring (a found mask that "
        "rounds off the part's corner, as a lid's where its screws sit), the part covering most of it, from this share "
        "on; 1 = off")
    contains_ratio: float = Field(0.9, ge=0, le=1, description="contains: share of b's mask inside a")
    gap_between_px: float = Field(15.0, ge=0, description="gap_between: part within this of the gap outline (px)")
    reference_px: int | None = Field(REFERENCE_PX, gt=0, description="the *_px thresholds are pixels of an image with this longest side; other sizes scale them (None: pixels of the image itself)")
    gap_group_px: float = Field(
        0.0, ge=0, description="gap_between: gap openings closer than this (px) are pieces of one cavity (a slit "
        "the cloud does not resolve) and are named by the parts around all of them; 0 (the default) = each gap "
        "is named by the parts along its own rim (40 before session 24: a cavity found beside the platter's moat "
        "was named by the moat's parts)")
    gap_between_share: float = Field(
        0.05, ge=0, le=1, description="gap_between: least share of the band around the gap outline each of the two "
        "parts covers (0.12 until session 26, still the truth's in reclaim.eval.predicates: a found opening lies a "
        "little off the true one, so the second part's share comes out smaller)")


class LcdConfig(BlockConfig):
    """LCD TV frame removal: scan edges, geometry checks and the milling path (docs/lcd.md)."""

    smoothing_window: int = Field(5, ge=1, description="median filter window over the range readings (samples; made odd)")
    step_window: int = Field(8, ge=2, description="samples either side whose medians are compared to find a step")
    edge_min_step_mm: float = Field(2.5, gt=0, description="a step counts as an edge above this change in distance (mm)")
    edge_hysteresis: float = Field(0.5, gt=0, le=1, description="an edge extends while its step stays above this fraction of edge_min_step_mm")
    beam_radius_mm: float = Field(2.0, ge=0, description="ultrasonic footprint radius along the pass; edges are corrected by it (mm)")
    sensor_height_mm: float = Field(250.0, gt=0, description="height of the sensor faces above the track during the scan (mm)")
    min_range_mm: float = Field(20.0, ge=0, description="readings at or below this are no echo (mm)")
    max_range_mm: float = Field(1000.0, gt=0, description="readings at or above this are no echo (mm)")
    sensor1_offset_mm: tuple[float, float] = Field((0.0, 0.0), description="sensor 1 beam axis minus head position (x, y) (mm)")
    sensor2_offset_mm: tuple[float, float] = Field((0.0, 0.0), description="sensor 2 beam axis minus head position (x, y) (mm)")
    position_sigma_mm: float = Field(0.1, ge=0, description="uncertainty of the logged head positions (mm)")
    min_tv_thickness_mm: float = Field(20.0, gt=0, description="surfaces lower than this above the track are track or fixation edge (mm)")
    max_recess_mm: float = Field(20.0, gt=0, description="largest step from frame top down to the screen surface (mm)")
    level_tolerance_mm: float = Field(3.0, ge=0, description="frame tops seen at the four sides agree within this (TV lies flat) (mm)")
    placement_tolerance_mm: float = Field(2.0, ge=0, description="the TV's bottom edge lies within this of the fixation edge (mm)")
    safety_margin_mm: float = Field(5.0, ge=0, description="the cut keeps this far outside the screen (inner frame edge) (mm)")
    tool_radius_mm: float = Field(3.0, ge=0, description="milling tool radius (mm)")
    cut_depth_extra_mm: float = Field(1.0, ge=0, description="cut this far below the screen surface: depth = recess + this (mm)")
    min_width_mm: float = Field(300.0, gt=0, description="smallest TV width accepted (mm)")
    max_width_mm: float = Field(1500.0, gt=0, description="largest TV width accepted (mm)")
    min_height_mm: float = Field(200.0, gt=0, description="smallest TV height accepted (mm)")
    max_height_mm: float = Field(1000.0, gt=0, description="largest TV height accepted (mm)")
    min_frame_width_mm: float = Field(5.0, ge=0, description="smallest plausible frame (bezel) width (mm)")
    max_frame_width_mm: float = Field(60.0, gt=0, description="largest plausible frame (bezel) width (mm)")
    frame_width_tolerance_mm: float = Field(8.0, ge=0, description="left/right or top/bottom frames may differ by this (mm)")
    feed_mm_min: float = Field(600.0, gt=0, description="milling feed rate (mm/min)")
    plunge_feed_mm_min: float = Field(150.0, gt=0, description="plunge feed rate into the frame (mm/min)")
    spindle_rpm: float = Field(18000.0, gt=0, description="spindle speed for M3 (rpm)")
    safe_z_mm: float = Field(20.0, gt=0, description="travel height above the frame top (mm)")
    confirm_pause: bool = Field(True, description="G-code stops (M0) at the start point for the operator to confirm")


class EstimatorConfig(BlockConfig):
    """Configuration of the whole state estimator (one section per block)."""

    screws: ScrewConfig = Field(default_factory=ScrewConfig)
    components: ComponentConfig = Field(default_factory=ComponentConfig)
    wires: WireConfig = Field(default_factory=WireConfig)
    gaps: GapConfig = Field(default_factory=GapConfig)
    stereo: StereoConfig = Field(default_factory=StereoConfig)
    calibration: CalibrationConfig = Field(default_factory=CalibrationConfig)
    relations: RelationsConfig = Field(default_factory=RelationsConfig)
    bookkeeping: BookkeepingConfig = Field(default_factory=BookkeepingConfig)
    lcd: LcdConfig = Field(default_factory=LcdConfig)
    concurrent: bool = Field(True, description="run independent blocks concurrently")

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False)


def load_config(path: str | Path | None = None, overrides: list[str] | None = None) -> EstimatorConfig:
    """Defaults, then the YAML file at ``path`` (if any), then ``key=value`` overrides."""
    if path is None:
        cfg = EstimatorConfig()
    else:
        p = Path(path)
        if not p.is_file():
            raise InputError("config file not found", path=p)
        try:
            data = yaml.safe_load(p.read_text(encoding="utf-8"))
        except (yaml.YAMLError, UnicodeDecodeError) as exc:
            raise InputError(f"not valid YAML ({str(exc).splitlines()[0]})", path=p) from exc
        try:
            cfg = EstimatorConfig.from_dict(data or {}, where=str(p))
        except ConfigError:
            raise
    return cfg.with_overrides(overrides) if overrides else cfg
