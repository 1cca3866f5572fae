"""Rendered disassembly sequences: the same drive photographed after each step.

:func:`render_sequence` renders one hard drive (one seed: one layout, one camera, one room) again
after every step of a disassembly, each look a new photo (fresh camera and depth noise). Parts
keep their truth ids across the looks, so what changed between two looks is known exactly:
:func:`truth_events` lists it. This is what the bookkeeping (thesis 5.9) is checked against
(:mod:`reclaim.eval.bookkeeping`).

The default steps (:data:`DISASSEMBLY`) follow a drive from closed to emptied:

==================  ==================================================================
``lid_on``          the closed drive
``lid_off``         the lid and its screws are gone, the internals show
``screws_out``      the clamp's and the magnet's screws are out
``magnet_moved``    the magnet was levered ~6 mm towards the platter
``platter_removed`` the clamp and the platter(s) are out
``failed_action``   a grasp of the magnet that did nothing: the same scene, a new photo
==================  ==================================================================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from ..scene import Observation, Scene
from .hdd import Edit
from .render import render

__all__ = ["Step", "SequenceFrame", "DISASSEMBLY", "render_sequence", "truth_events"]


@dataclass(frozen=True)
class Step:
    """One look of a disassembly sequence.

    Attributes:
        name: what the look shows (``"screws_out"``).
        stage: the drive's stage (``"lid_on"`` or ``"lid_off"``: later steps edit the lid-off drive).
        edit: parts removed, unscrewed or moved so far (cumulative).
        action: the action executed before this look: ``(name, truth label of its target)``,
            e.g. ``("grasp", "magnet")``, or None.
    """

    name: str
    stage: str
    edit: Edit = field(default_factory=Edit)
    action: tuple[str, str] | None = None


_OUT = frozenset({"platters_clamp", "magnet"})
_MOVE = (("magnet", -6.0, 0.0),)
#: the default sequence: lid off, screws out, magnet moved, platter removed, a failed action
DISASSEMBLY: tuple[Step, ...] = (
    Step("lid_on", "lid_on"),
    Step("lid_off", "lid_off", Edit(), ("remove", "lid")),
    Step("screws_out", "lid_off", Edit(unscrew=_OUT), ("unscrew", "screw")),
    Step("magnet_moved", "lid_off", Edit(unscrew=_OUT, move=_MOVE), ("lever", "magnet")),
    Step("platter_removed", "lid_off", Edit(unscrew=_OUT, move=_MOVE, remove=frozenset({"platters_clamp", "platter"})),
         ("remove", "platter")),
    Step("failed_action", "lid_off", Edit(unscrew=_OUT, move=_MOVE, remove=frozenset({"platters_clamp", "platter"})),
         ("grasp", "magnet")),
)


@dataclass
class SequenceFrame:
    """One rendered look of a sequence.

    Attributes:
        step: the step it shows.
        observation: what the rig saw (``timestamp`` one minute after the previous look).
        truth: the exact scene; ids are the same part's in every frame.
        meta: render details (seed, frame index).
    """

    step: Step
    observation: Observation
    truth: Scene
    meta: dict[str, Any] = field(default_factory=dict)


def render_sequence(seed: int, *, steps: tuple[Step, ...] = DISASSEMBLY, size: tuple[int, int] = (1382, 986),
                    form_factor: str | None = None, cloud: bool = True, n_points: int = 150_000,
                    lighting: str | None = None, background: str | None = None, t0: float = 1.0e9,
                    interval_s: float = 60.0) -> list[SequenceFrame]:
    """Render the same drive after each step of a disassembly.

    Args:
        seed: the drive (layout, camera, room, lighting); the same seed gives the same bytes.
        steps: the looks (default :data:`DISASSEMBLY`).
        size: image (width, height) in pixels.
        form_factor: ``"3.5"`` or ``"2.5"``; random when None.
        cloud: compute the point clouds.
        n_points: about this many cloud points per look.
        lighting: lighting preset (random when None), the same in every look.
        background: background preset (random when None), the same in every look.
        t0: timestamp of the first look (s).
        interval_s: time between two looks (s).

    Returns:
        One :class:`SequenceFrame` per step.

    Example:
        >>> frames = render_sequence(3, size=(320, 228), cloud=False)
        >>> [f.step.name for f in frames][:3]
        ['lid_on', 'lid_off', 'screws_out']
    """
    if not steps:
        raise InputError("steps: expected at least one step, found none")
    for st in steps:
        if st.stage not in ("lid_on", "lid_off"):
            raise InputError(f"step {st.name!r}: stage must be 'lid_on' or 'lid_off' (later steps edit the lid-off "
                             f"drive), found {st.stage!r}")
    ff = form_factor or ("3.5" if np.random.default_rng([seed, 1]).random() < 0.8 else "2.5")
    common = dict(size=size, form_factor=ff, cloud=cloud, n_points=n_points, lighting=lighting,
                  background_kind=background, damage=0.0)

    def look(k: int, light: Any = None, env: Any = None):
        return render(np.random.default_rng(seed), "hdd", stage=steps[k].stage, edit=steps[k].edit,
                      noise_rng=np.random.default_rng([seed, 1000 + k]), light=light, env=env, **common)

    # the lid-off looks draw the same room lighting (the edits leave every random draw as it is);
    # a lid-on look draws it differently, so it gets theirs
    rendered: dict[int, Any] = {}
    ref = next((k for k, st in enumerate(steps) if st.stage == "lid_off"), None)
    if ref is not None:
        rendered[ref] = look(ref)
    frames = []
    for k, st in enumerate(steps):
        r = rendered.get(k)
        if r is None:
            r = look(k, rendered[ref].light, rendered[ref].env) if ref is not None else look(k)
        obs = r.observation
        obs = Observation(rgb=obs.rgb, cloud=obs.cloud, depth=obs.depth, cloud_fields=obs.cloud_fields, rig=obs.rig,
                          table_angle_deg=obs.table_angle_deg, timestamp=t0 + k * interval_s,
                          source={"synth": f"hdd/sequence/{seed}/{st.name}"},
                          meta={**obs.meta, "sequence_step": st.name, "sequence_index": k})
        frames.append(SequenceFrame(st, obs, r.truth, {"seed": seed, "index": k}))
    return frames


def truth_events(prev: Scene, cur: Scene, *, prev_step: Step | None = None, step: Step | None = None
                 ) -> dict[str, list[str]]:
    """What changed between two truth looks of a sequence (components and screws; artefacts left out).

    Args:
        prev: the truth scene of a look.
        cur: the truth scene of the next look.
        prev_step: the step ``prev`` shows.
        step: the step ``cur`` shows; a part counts as moved when its edit moves the part's label
            and ``prev_step``'s did not (its screws move with it).

    Returns:
        ``{"removed": ids, "added": ids, "moved": ids, "unchanged": ["scene"] or []}``, truth ids.
    """
    def ids(s: Scene) -> dict[str, Any]:
        out = {c.id: c for c in s.components}
        out.update({sc.id: sc for sc in s.screws if sc.label == "screw"})
        return out

    a, b = ids(prev), ids(cur)
    removed = sorted(set(a) - set(b))
    added = sorted(set(b) - set(a))
    moved = []
    if step is not None:
        newly = {lab for lab, *_ in step.edit.move} - ({lab for lab, *_ in prev_step.edit.move} if prev_step else set())
        hosts = {c.id for c in cur.components if c.label in newly}
        fastened = {p.args[0] for p in cur.predicates if p.name == "screw_fastens" and p.args[1] in hosts}
        moved = sorted(i for i in set(a) & set(b) if i in hosts or i in fastened)
    unchanged = ["scene"] if not (removed or added or moved) else []
    return {"removed": removed, "added": added, "moved": moved, "unchanged": unchanged}
