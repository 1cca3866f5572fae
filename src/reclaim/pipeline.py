"""StateEstimator: the whole flow (the thesis' Algorithm 1), and the only place that knows its order.

1. gaps on the point cloud (the stereo view, table tilted to the stereo angle);
2. components, screws and wires on the image (the monocular view, table flat);
3. everything into the world frame through the rig;
4. predicates and affordances;
5. bookkeeping against the previous look.

Blocks are built once from :class:`~reclaim.config.EstimatorConfig` (models loaded once). A
block switched off in the config is skipped; a block this install does not have yet is skipped
with a warning in the report. Blocks that do not depend on each other (the cloud block and the
image blocks) run concurrently when ``config.concurrent`` is set.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from . import __version__
from .bookkeeping import Bookkeeper
from .config import EstimatorConfig
from .errors import InputError, ModelError
from .scene import Affordance, Entities, Observation, Scene, SceneReport

__all__ = ["StateEstimator", "Table", "RecordedTable", "analyze"]


class Table(Protocol):
    """A tilting table with its sensors (a real one, or a recorded pair of looks)."""

    def tilt(self, angle_deg: float) -> None: ...

    def capture(self) -> Observation: ...


@dataclass
class RecordedTable:
    """A :class:`Table` that plays back recorded observations by table angle."""

    looks: dict[float, Observation]
    angle: float = 0.0
    log: list[float] = field(default_factory=list)

    def tilt(self, angle_deg: float) -> None:
        if angle_deg not in self.looks:
            raise InputError(f"no recorded look at table angle {angle_deg} deg (have {sorted(self.looks)})")
        self.angle = angle_deg
        self.log.append(angle_deg)

    def capture(self) -> Observation:
        return self.looks[self.angle]


@dataclass
class _Block:
    name: str
    run: Callable[..., Any]
    version: str = ""
    #: an image block that also takes the cloud look (``run(image_obs, cloud_obs)``)
    with_cloud: bool = False
    #: a block that takes the previous look's scene (``run(..., previous=scene)``)
    with_previous: bool = False


class StateEstimator:
    """Built once from a config; :meth:`analyze` turns observations into a :class:`SceneReport`.

    Args:
        config: the estimator's configuration (defaults if None).
        session_path: JSON file of the bookkeeping session (None: kept in memory only).
        session: name of the session.
    """

    def __init__(self, config: EstimatorConfig | None = None, *, session_path: str | Path | None = None,
                 session: str = "default") -> None:
        self.config = config or EstimatorConfig()
        self.warnings: list[str] = []
        self.cloud_blocks: list[_Block] = []
        self.image_blocks: list[_Block] = []
        self._build()
        self.book = Bookkeeper(self.config.bookkeeping, path=session_path, session=session)
        #: the gap openings of the last analysis projected into its image (for overlays)
        self.last_gap_outlines: dict[str, np.ndarray] = {}

    # -- construction -----------------------------------------------------------------------
    def _build(self) -> None:
        cfg = self.config
        if cfg.gaps.enabled:
            try:
                from .gaps import GapDetector
            except ImportError as exc:
                self.warnings.append(f"gaps: block not available in this install ({exc})")
            else:
                gcfg = cfg.gaps
                if self._pockets():  # small pockets looked for too; those between no two parts go later
                    gcfg = gcfg.model_copy(update={"local_small_opening_cm2": cfg.gaps.pocket_opening_cm2})
                det = GapDetector(gcfg)
                self.cloud_blocks.append(_Block("gaps", lambda obs, det=det: det.detect(obs)))
        for name, enabled in (("components", cfg.components.enabled), ("screws", cfg.screws.enabled),
                              ("wires", cfg.wires.enabled)):
            if not enabled:
                continue
            factory = _IMAGE_BLOCKS.get(name)
            block = None
            if factory is not None:
                try:
                    block = factory(cfg)
                except (ImportError, ModelError) as exc:
                    self.warnings.append(f"{name}: block not available in this install ({exc})")
                    continue
            if block is None:
                self.warnings.append(f"{name}: block not available in this install")
                continue
            self.image_blocks.append(block)

    # -- analysis -----------------------------------------------------------------------------
    def analyze(self, observations: Observation | Sequence[Observation], *, action: Affordance | None = None,
                timestamp: float | None = None) -> SceneReport:
        """Analyse one look (an RGB-D observation, or an image look plus a cloud look).

        Args:
            observations: one Observation with rgb and/or cloud/depth, or several (the image is
                taken from the first that has one, the cloud likewise).
            action: the action executed since the previous look (for the bookkeeping).
            timestamp: time of the look (default: the observation's).
        """
        obs_list = [observations] if isinstance(observations, Observation) else list(observations)
        if not obs_list:
            raise InputError("analyze: expected at least one observation, found none")
        img_obs = next((o for o in obs_list if o.rgb is not None), None)
        cloud_obs = next((o for o in obs_list if o.cloud is not None), None)
        if cloud_obs is None and img_obs is not None and img_obs.depth is not None:
            cloud_obs = _cloud_from_depth(img_obs)
        if img_obs is None and cloud_obs is None:
            raise InputError("analyze: the observations hold neither an image nor a point cloud")
        timings: dict[str, float] = {}
        warnings = list(self.warnings)
        results: dict[str, Any] = {}
        t_all = time.perf_counter()

        ts_look = timestamp if timestamp is not None else ((img_obs or cloud_obs).timestamp or time.time())
        previous = self.book.previous(ts_look) if self.config.bookkeeping.enabled else None
        if previous is not None and action is not None and action.target:
            # the look tells whether the action worked: its target needs the full threshold to be still there
            previous = previous.replace(screws=[s for s in previous.screws if s.id != action.target])

        def run(block: _Block, obs: Observation) -> tuple[str, Any, float]:
            t0 = time.perf_counter()
            kw = {"previous": previous} if block.with_previous else {}
            out = block.run(obs, cloud_obs if cloud_obs is not obs else None, **kw) if block.with_cloud \
                else block.run(obs, **kw)
            return block.name, out, time.perf_counter() - t0

        jobs = [(b, cloud_obs) for b in self.cloud_blocks if cloud_obs is not None]
        jobs += [(b, img_obs) for b in self.image_blocks if img_obs is not None]
        if self.config.concurrent and len(jobs) > 1:
            with ThreadPoolExecutor(max_workers=min(4, len(jobs))) as pool:
                done = list(pool.map(lambda j: run(*j), jobs))
        else:
            done = [run(*j) for j in jobs]
        for name, out, dt in done:
            results[name] = out
            timings[name] = dt
        if cloud_obs is None and self.cloud_blocks:
            warnings.append("gaps: no point cloud or depth map given; gap detection skipped")

        gaps = Entities()
        pockets: set[str] = set()
        if "gaps" in results:
            res = results["gaps"]
            gaps = res.gaps
            warnings.extend(f"gaps: {w}" for w in getattr(res, "warnings", []))
            if self._pockets():
                from .gaps import small_openings

                pockets = small_openings(res, self.config.gaps)
                if "components" not in results:  # no parts for them to lie between: the detector's own rule
                    gaps = Entities([g for g in gaps if g.id not in pockets])
                    pockets = set()
        scene = Scene(
            components=results.get("components", Entities()),
            screws=results.get("screws", Entities()),
            wires=results.get("wires", Entities()),
            gaps=gaps,
            image_size=img_obs.image_size if img_obs is not None else None,
            frame=(cloud_obs.rig.cloud_frame if cloud_obs is not None and cloud_obs.rig is not None else "camera"),
        ).with_ids()

        t0 = time.perf_counter()
        scene, gap_outlines = _to_world(scene, img_obs, cloud_obs, warnings)
        self.last_gap_outlines = gap_outlines
        timings["world"] = time.perf_counter() - t0

        if self.config.relations.enabled:
            from .relations import PredicateContext, derive

            t0 = time.perf_counter()
            depth = img_obs.depth if img_obs is not None else None
            scene = derive(scene, config=self.config.relations,
                           context=PredicateContext(gap_outlines_px=gap_outlines, depth=depth))
            if pockets:
                scene = _drop_lone_pockets(scene, pockets)
                kept = {g.id for g in scene.gaps}
                self.last_gap_outlines = {k: v for k, v in gap_outlines.items() if k in kept}
            timings["relations"] = time.perf_counter() - t0
        report = SceneReport(
            scene=scene, config=self.config.to_dict(), timings=timings, models=self.model_versions(),
            observation=(img_obs or cloud_obs).summary(), warnings=tuple(warnings), version=__version__,
            created=time.time(),
        )
        if self.config.bookkeeping.enabled:
            t0 = time.perf_counter()
            report = self.book.register(report, timestamp=ts_look, action=action)
            timings = dict(report.timings)
            timings["bookkeeping"] = time.perf_counter() - t0
        timings["total"] = time.perf_counter() - t_all
        return SceneReport(scene=report.scene, config=report.config, timings=timings, models=report.models,
                           observation=report.observation, warnings=report.warnings, version=report.version,
                           created=report.created)

    def _pockets(self) -> bool:
        """Whether small pockets are looked for (``gaps.pocket_opening_cm2``, kept between two parts)."""
        c = self.config
        p = c.gaps.pocket_opening_cm2
        return (p is not None and p < c.gaps.local_small_opening_cm2 and c.components.enabled
                and c.relations.enabled)

    def analyze_table(self, table: Table, *, action: Affordance | None = None) -> SceneReport:
        """The thesis' two-view sequence: tilt to the stereo angle, take the cloud; tilt to the
        monocular angle, take the image; then analyse both.
        """
        cal = self.config.calibration
        table.tilt(cal.stereo_table_angle_deg)
        cloud_look = table.capture()
        table.tilt(cal.mono_table_angle_deg)
        image_look = table.capture()
        return self.analyze([image_look, cloud_look], action=action)

    def model_versions(self) -> dict[str, str]:
        return {b.name: b.version for b in self.image_blocks + self.cloud_blocks if b.version}


def _drop_lone_pockets(scene: Scene, pockets: set[str]) -> Scene:
    """The scene without the small pockets (``pockets``, gap ids) that lie between no two parts, nor
    the predicates and affordances naming them: a lever there would pry nothing off anything.
    """
    between = {p.args[0] for p in scene.predicates if p.name == "gap_between" and p.value and p.args}
    drop = pockets - between
    if not drop:
        return scene
    return scene.replace(gaps=Entities([g for g in scene.gaps if g.id not in drop]),
                         predicates=tuple(p for p in scene.predicates if not drop & set(p.args)),
                         affordances=tuple(a for a in scene.affordances if a.target not in drop))


def _screw_block(cfg: EstimatorConfig) -> _Block:
    from .screws import ScrewDetector

    det = ScrewDetector(cfg.screws)

    def run(obs: Observation, cloud_obs: Observation | None = None, *, previous: Scene | None = None) -> Entities:
        # the screws of the previous look keep a lower threshold (hysteresis; ``screws.track_threshold``)
        track = None
        if previous is not None and len(previous.screws):
            track = np.array([[*s.center_xy, s.radius_px] for s in previous.screws
                              if s.center_xy is not None and s.radius_px], np.float64).reshape(-1, 3)
        return det.run(obs, cloud_obs, track=track)

    return _Block("screws", run, det.version, with_cloud=True, with_previous=True)


def _component_block(cfg: EstimatorConfig) -> _Block:
    from .components import ComponentSegmenter

    seg = ComponentSegmenter(cfg.components)
    return _Block("components", lambda obs: seg.segment(obs.rgb), seg.version)


def _wire_block(cfg: EstimatorConfig) -> _Block:
    from .wires import WireSegmenter

    seg = WireSegmenter(cfg.wires)
    return _Block("wires", lambda obs: seg.segment(obs.rgb), seg.version)


#: image blocks by name: factory(config) -> _Block; a factory raising ImportError or ModelError
#: (the block or its weights are missing from this install) leaves a warning instead
_IMAGE_BLOCKS: dict[str, Callable[[EstimatorConfig], _Block | None]] = {
    "components": _component_block, "screws": _screw_block, "wires": _wire_block}


def _cloud_from_depth(obs: Observation) -> Observation | None:
    """An RGB-D look: its depth map turned into a cloud through the RGB camera."""
    if obs.rig is None or obs.rig.rgb_camera not in obs.rig.cameras:
        return None
    from .io.clouds import depth_to_cloud

    cam = obs.rig.cameras[obs.rig.rgb_camera]
    cloud = depth_to_cloud(obs.depth, cam)
    return Observation(cloud=cloud.cloud, cloud_fields=cloud.cloud_fields, rig=obs.rig, timestamp=obs.timestamp,
                       table_angle_deg=obs.table_angle_deg, source=obs.source, meta=cloud.meta)


def _to_world(scene: Scene, img_obs: Observation | None, cloud_obs: Observation | None,
              warnings: list[str]) -> tuple[Scene, dict[str, np.ndarray]]:
    """World coordinates for every entity, and the gap openings projected into the image."""
    rig = (img_obs.rig if img_obs is not None else None) or (cloud_obs.rig if cloud_obs is not None else None)
    if rig is None:
        if len(scene.gaps) or len(scene.screws) or len(scene.components):
            warnings.append("world: no rig (calibration) given; entities stay in their sensor frames")
        return scene, {}
    from .errors import ReclaimError
    from .geometry import Projector, project_scene

    img_angle = img_obs.table_angle_deg if img_obs is not None else 0.0
    cloud_angle = cloud_obs.table_angle_deg if cloud_obs is not None else img_angle
    try:
        proj = Projector.from_rig(rig)
        scene = project_scene(
            scene, proj, depth_map=img_obs.depth if img_obs is not None else None,
            cloud=cloud_obs.cloud if cloud_obs is not None else None, image_angle_deg=img_angle,
            cloud_angle_deg=cloud_angle, world_angle_deg=0.0, camera=rig.rgb_camera, cloud_frame=rig.cloud_frame)
        outlines: dict[str, np.ndarray] = {}
        if img_obs is not None and rig.rgb_camera in rig.cameras:
            for g in scene.gaps:
                if len(g.opening) >= 3:
                    px = proj.to_pixels(g.opening, rig.rgb_camera, angle_deg=img_angle, frame=rig.cloud_frame,
                                        frame_angle_deg=cloud_angle)
                    if np.isfinite(px).all():
                        outlines[g.id] = px
    except ReclaimError as exc:
        warnings.append(f"world: projection failed ({exc}); entities stay in their sensor frames")
        return scene, {}
    return scene, outlines


def analyze(observations: Observation | Sequence[Observation], *, config: EstimatorConfig | None = None) -> SceneReport:
    """One-shot analysis with a fresh :class:`StateEstimator`."""
    return StateEstimator(config).analyze(observations)
