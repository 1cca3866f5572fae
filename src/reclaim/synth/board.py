"""A screw board: every head type and every artefact on the plates they are found on.

Drives use a few head types (mostly Torx), so drive renders alone leave Allen 4, Slotted 6.5/10
and PH2 nearly unseen. The ``board`` family renders one to three plates (cast or brushed
aluminium, steel, solder mask, plastic, dark coating) with a jittered grid of screws whose types
are drawn uniformly from the 12, at the head diameters their drive sizes come with, mixed with
the artefacts (empty screw holes, stickers, printed circles, capacitors, transistors, rivets,
bearing pivots). It goes through the same canvas, shading, camera and truth as the drives, so
its screws look like theirs; it is what the screw classifiers learn the rarer types from.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .hdd import HDDBuild, _Builder
from .scene2d import Canvas, rect_mm
from .screwheads import HEAD_TYPE_NAMES, HEAD_TYPES, HOST_ARTEFACTS, RAISED_ARTEFACTS

__all__ = ["BOARD_STAGES", "BOARD_SIZE_MM", "build_board"]

BOARD_STAGES: tuple[str, ...] = ("board",)
BOARD_SIZE_MM = (140.0, 96.0)
_PLATES = ("cast_aluminium", "brushed_aluminium", "machined_aluminium", "lid_steel", "steel_dark", "dark_coating",
           "solder_mask_green", "solder_mask_blue", "solder_mask_black", "black_plastic", "white_plastic", "nickel")


def build_board(canvas: Canvas, rng: np.random.Generator, *, stage: str | None = None, p_artefact: float = 0.35,
                **_: Any) -> HDDBuild:
    """Draw a screw board into ``canvas`` (centred at the projector's device origin).

    Args:
        canvas: the canvas.
        rng: random generator.
        stage: ``"board"`` (the only stage).
        p_artefact: fraction of grid places that get an artefact instead of a screw.

    Returns:
        What was drawn; screws fasten the plate they sit on.
    """
    L, Wd = BOARD_SIZE_MM
    b = _Builder(canvas, rng, L, Wd)
    b.joints = None  # a test board: every screw its own type and size
    build = HDDBuild(stage="board", form_factor="board", footprint_mm=(L, Wd))
    b.build = build
    # one base plate, optionally split into raised sub-plates of other materials
    n_plates = int(rng.integers(1, 4))
    cuts = np.sort(rng.uniform(0.3, 0.7, n_plates - 1)) * L if n_plates > 1 else np.zeros(0)
    edges = np.concatenate([[0.0], cuts, [L]])
    plates = []
    for k in range(n_plates):
        x0, x1 = edges[k] + (0.6 if k else 0.0), edges[k + 1] - (0.6 if k < n_plates - 1 else 0.0)
        h = float(rng.uniform(2.0, 6.0) + (rng.uniform(0.0, 4.0) if k else 0.0))
        mat = str(rng.choice(_PLATES))
        lay = b.part("", "plate", [rect_mm(x0, 0.0, x1, Wd, chamfer=float(rng.uniform(0, 4)))], h, mat,
                     brush_local=float(rng.uniform(0, np.pi)))
        if lay is None:
            continue
        b.scratches(lay, int(rng.integers(0, 30)), strength=0.1, length_px=20 * canvas.proj.px_per_mm(h * 1e-3))
        plates.append((lay, x0, x1, h))
    # grid places, jittered; the head sizes decide the spacing
    pitch = float(rng.uniform(13.0, 19.0))
    xs = np.arange(pitch * 0.6, L - pitch * 0.4, pitch)
    ys = np.arange(pitch * 0.6, Wd - pitch * 0.4, pitch)
    places = [(x + rng.normal(0, pitch * 0.08), y + rng.normal(0, pitch * 0.08)) for x in xs for y in ys]
    order = rng.permutation(len(places))
    kinds = ["artefact" if rng.random() < p_artefact else "screw" for _ in places]
    raised: list[tuple[Any, tuple[float, float], str, float]] = []
    screws: list[tuple[Any, tuple[float, float], str, float]] = []
    for i in order:
        p = places[i]
        host = next((pl for pl in plates if pl[1] + 4 < p[0] < pl[2] - 4), None)
        if host is None:
            continue
        lay, _, _, h = host
        if kinds[i] == "screw":
            t = str(rng.choice(HEAD_TYPE_NAMES))
            ht = HEAD_TYPES[t]
            d = float(rng.uniform(*ht.head_diameter_mm))
            if d > pitch * 0.85:
                d = pitch * 0.85
            screws.append((lay, p, t, d))
        else:
            kind = str(rng.choice(HOST_ARTEFACTS + RAISED_ARTEFACTS))
            if kind in HOST_ARTEFACTS:  # cut into the plate before it is composited
                b.host_artefact(lay, p, kind, float(rng.uniform(2.5, min(9.0, pitch * 0.7))), h)
            else:
                raised.append((lay, p, kind, h))
    idx = {}
    for lay, *_ in plates:
        idx[lay.name] = b.add(lay)
    for lay, p, t, d in screws:
        b.screw(idx[lay.name], lay, p, t, h_guess_mm=float(lay.meta["h_mm"]), head_diameter_mm=d)
    for lay, p, kind, h in raised:
        b.raised_artefact(lay, p, kind, h)
    build.params = {"plates": [{"material": lay.meta["material"], "h_mm": h} for lay, _, _, h in plates],
                    "pitch_mm": pitch, "places": len(places)}
    return build
