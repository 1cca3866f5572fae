import cv2
import numpy as np
import pytest

from reclaim.config import RelationsConfig
from reclaim.relations import PredicateContext, derive, predicate_set
from reclaim.scene import Component, Gap, Scene, Screw, Wire


def drive_scene(seed: int, h: int = 600, w: int = 800):
    """A drive-like layout with known relations: a bay holding a platter and a magnet, screws
    on the bay, a wire from the magnet to a connector, a gap between magnet and bay wall."""
    rng = np.random.default_rng(seed)
    ox, oy = rng.integers(20, 60, size=2)
    bay_full = np.zeros((h, w), np.uint8)
    cv2.rectangle(bay_full, (int(ox), int(oy)), (int(ox) + 600, int(oy) + 450), 1, -1)
    platter = np.zeros((h, w), np.uint8)
    pc = (int(ox) + 220 + int(rng.integers(-10, 10)), int(oy) + 220)
    cv2.circle(platter, pc, 160, 1, -1)
    magnet = np.zeros((h, w), np.uint8)
    mx = int(ox) + 440
    cv2.rectangle(magnet, (mx, int(oy) + 40), (mx + 110, int(oy) + 180), 1, -1)
    conn = np.zeros((h, w), np.uint8)
    cv2.rectangle(conn, (int(ox) + 470, int(oy) + 330), (int(ox) + 540, int(oy) + 390), 1, -1)
    lid_mask = np.zeros((h, w), bool)
    bay = bay_full.astype(bool) & ~platter.astype(bool) & ~magnet.astype(bool) & ~conn.astype(bool)
    comps = [Component.from_mask(bay, id="bay_0", label="bay", height_m=0.0),
             Component.from_mask(platter.astype(bool), id="platter_0", label="platter", height_m=0.004),
             Component.from_mask(magnet.astype(bool), id="magnet_0", label="magnet", height_m=0.012),
             Component.from_mask(conn.astype(bool), id="fpc_0", label="fpc", height_m=0.006)]
    del lid_mask
    corners = [(ox + 20, oy + 20), (ox + 580, oy + 20), (ox + 20, oy + 430), (ox + 580, oy + 430)]
    screws = [Screw(id=f"screw_{i}", score=0.95, center_xy=c, radius_px=9, head_type="T8") for i, c in enumerate(corners)]
    screws.append(Screw(id="screw_m", score=0.9, center_xy=(mx + 55, int(oy) + 110), radius_px=8, head_type="T6"))
    t = np.linspace(0, 1, 30)[:, None]
    a, b = np.array([mx + 30, oy + 170.0]), np.array([ox + 500, oy + 345.0])
    wire_pts = a + (b - a) * t
    wire = Wire(id="wire_0", polylines=[wire_pts], width_px=4, endpoints_xy=wire_pts[[0, -1]], length_px=200)
    gap_outline = np.array([[mx - 14, oy + 60], [mx - 2, oy + 60], [mx - 2, oy + 160], [mx - 14, oy + 160]], float)
    gap = Gap(id="gap_0")
    scene = Scene(components=comps, screws=screws, wires=[wire], gaps=[gap], image_size=(h, w))
    truth = {
        ("screw_fastens", "screw_0", "bay_0"), ("screw_fastens", "screw_1", "bay_0"),
        ("screw_fastens", "screw_2", "bay_0"), ("screw_fastens", "screw_3", "bay_0"),
        ("screw_fastens", "screw_m", "magnet_0"),
        ("contains", "bay_0", "platter_0"), ("contains", "bay_0", "magnet_0"), ("contains", "bay_0", "fpc_0"),
        ("wire_connects", "wire_0", "magnet_0", "fpc_0"),
        ("gap_between", "gap_0", "bay_0", "magnet_0"),
    }
    return scene, truth, {"gap_0": gap_outline}


@pytest.mark.parametrize("seed", [101, 202, 303])
def test_predicates_match_the_layout(seed):
    scene, truth, outlines = drive_scene(seed)
    out = derive(scene, context=PredicateContext(gap_outlines_px=outlines))
    got = predicate_set(out.predicates, ("screw_fastens", "contains", "wire_connects", "gap_between"))
    gb = {p for p in got if p[0] == "gap_between"}
    # gap_between is unordered in its two parts
    got = {p for p in got if p[0] != "gap_between"} | {("gap_between", "gap_0", *sorted(p[2:])) for p in gb}
    want = {p for p in truth if p[0] != "gap_between"} | {("gap_between", "gap_0", "bay_0", "magnet_0")}
    assert got == want


def test_next_to_above_occludes_and_blocked_by():
    scene, _, _ = drive_scene(5)
    preds = predicate_set(derive(scene).predicates)
    assert ("next_to", "platter_0", "magnet_0") not in preds  # 60 px apart
    assert ("above", "magnet_0", "bay_0") in preds
    assert ("blocked_by", "magnet_0", "screw_m") in preds
    assert ("blocked_by", "bay_0", "screw_0") in preds
    # a part lying over another: move the magnet so it overlaps the platter's outline
    comps = list(scene.components)
    plat = comps[1].mask.copy()
    mag = np.zeros_like(plat)
    ys, xs = np.nonzero(plat)
    cx, cy = int(xs.mean()), int(ys.mean())
    mag[cy - 30:cy + 30, cx + 120:cx + 220] = True
    plat &= ~mag
    comps[1] = Component.from_mask(plat, id="platter_0", label="platter", height_m=0.004)
    comps[2] = Component.from_mask(mag, id="magnet_0", label="magnet", height_m=0.012)
    comps[0] = Component.from_mask(comps[0].mask & ~mag, id="bay_0", label="bay", height_m=0.0)
    preds = predicate_set(derive(scene.replace(components=comps, screws=[], wires=[], gaps=[])).predicates)
    assert ("occludes", "magnet_0", "platter_0") in preds
    assert ("blocked_by", "platter_0", "magnet_0") in preds
    assert ("next_to", "magnet_0", "platter_0") in preds and ("next_to", "platter_0", "magnet_0") in preds


def test_heights_from_depth_map():
    scene, _, _ = drive_scene(9)
    comps = [c.replace(height_m=None) for c in scene.components]
    depth = np.full(scene.image_size, 0.35, np.float32)
    depth[comps[2].mask] = 0.338  # the magnet is 12 mm closer to the camera
    ctx = PredicateContext(depth=depth)
    preds = predicate_set(derive(scene.replace(components=comps), context=ctx).predicates)
    assert ("above", "magnet_0", "bay_0") in preds
    assert not any(p[0] == "above" and p[1] == "bay_0" for p in preds)


def test_thresholds_come_from_config():
    scene, _, _ = drive_scene(1)
    # pixels of this 800x600 image itself (reference_px None): the parts are 60 px apart
    near = predicate_set(derive(scene, config=RelationsConfig(next_to_px=80, reference_px=None)).predicates)
    far = predicate_set(derive(scene, config=RelationsConfig(next_to_px=1, reference_px=None)).predicates)
    assert ("next_to", "platter_0", "magnet_0") in near
    assert ("next_to", "platter_0", "magnet_0") not in far


def test_affordances():
    scene, _, outlines = drive_scene(4)
    scene = scene.replace(gaps=[Gap(id="gap_0", lever_at=(0.1, 0.2, 0.0), lever_direction=(0, 0, -1), lever_width_m=0.01)],
                          wires=[scene.wires[0].replace(cut_points_xy=[[500.0, 300.0]])])
    out = derive(scene, context=PredicateContext(gap_outlines_px=outlines))
    names = [(a.name, a.target) for a in out.affordances]
    assert ("unscrew", "screw_0") in names and ("cut", "wire_0") in names and ("lever", "gap_0") in names
    unscrew = [a for a in out.affordances if a.name == "unscrew" and a.target == "screw_m"][0]
    assert unscrew.params["bit"] == "torx6"
    grasp_targets = {a.target for a in out.affordances if a.name == "grasp"}
    assert "magnet_0" not in grasp_targets  # a screw fastens it
    assert "platter_0" in grasp_targets
    g = [a for a in out.affordances if a.name == "grasp" and a.target == "platter_0"][0]
    assert g.params["width_px"] == pytest.approx(321, abs=4)  # the platter's diameter


def test_empty_scene():
    assert derive(Scene()).predicates == []


def test_full_resolution_masks_are_scaled():
    scene, truth, outlines = drive_scene(7)
    big = []
    for c in scene.components:
        m = cv2.resize(c.mask.astype(np.uint8), (3200, 2400), interpolation=cv2.INTER_NEAREST).astype(bool)
        big.append(Component.from_mask(m, id=c.id, label=c.label, height_m=c.height_m))
    screws = [s.replace(center_xy=s.center_xy * 4, radius_px=s.radius_px * 4) for s in scene.screws]
    got = predicate_set(derive(Scene(components=big, screws=screws, image_size=(2400, 3200))).predicates, ("screw_fastens", "contains"))
    assert got == {p for p in truth if p[0] in ("screw_fastens", "contains")}


@pytest.mark.parametrize("x_end", [335, 345, 352, 356])
def test_gap_between_takes_a_part_along_a_short_stretch_of_a_long_gap(x_end):
    """A long channel in the bay that reaches the platter only at its end: the platter covers
    7-14 % of the band around the outline, enough by default (5 %), not at 15 %; the truth of the
    evaluation (12 %) names the pair only where the platter lines 12 % of it."""
    from reclaim.eval.predicates import TRUTH_GAP_BETWEEN_SHARE, truth_relations

    h, w = 600, 800
    platter = np.zeros((h, w), bool)
    platter[:, 320:] = True
    comps = [Component.from_mask(~platter, id="bay_0", label="bay"),
             Component.from_mask(platter, id="platter_0", label="platter")]
    scene = Scene(components=comps, gaps=[Gap(id="gap_0")], image_size=(h, w))
    ctx = PredicateContext(gap_outlines_px={"gap_0": np.array([[40, 300], [x_end, 300], [x_end, 310], [40, 310]], float)})
    got = [p for p in derive(scene, context=ctx).predicates if p.name == "gap_between"]
    assert [p.args for p in got] == [("gap_0", "bay_0", "platter_0")]
    share = got[0].params["shares"][1]
    assert 0.05 <= share < 0.15
    strict = derive(scene, config=RelationsConfig(gap_between_share=0.15), context=ctx).predicates
    assert not [p for p in strict if p.name == "gap_between"]
    truth = [p for p in derive(scene, config=truth_relations(), context=ctx).predicates if p.name == "gap_between"]
    assert bool(truth) == (share >= TRUTH_GAP_BETWEEN_SHARE)


def test_nearby_gap_pieces_are_named_by_their_own_rims_or_as_one_cavity():
    """A slot beside the platter found in two pieces 12 px apart (the cloud missed a neck between them):
    the lower piece has the magnet on its other side. By default (gap_group_px 0) each piece is named
    by the parts along its own rim: the lower one lies between the bay and the magnet. With
    gap_group_px 40 both are pieces of one cavity, named by the parts around both (bay and platter). A
    third gap far away keeps its own neighbours either way."""
    h, w = 600, 800
    platter = np.zeros((h, w), bool)
    platter[:, 320:] = True
    magnet = np.zeros((h, w), bool)
    magnet[400:, 150:300] = True
    magnet[562:, 150:320] = True    # also below the lower piece
    bay = ~platter & ~magnet
    comps = [Component.from_mask(bay, id="bay_0", label="bay"),
             Component.from_mask(platter, id="platter_0", label="platter"),
             Component.from_mask(magnet, id="magnet_0", label="magnet")]

    def box(x0, y0, x1, y1):
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)

    gaps = [Gap(id="gap_0"), Gap(id="gap_1"), Gap(id="gap_2")]
    ctx = PredicateContext(gap_outlines_px={"gap_0": box(300, 40, 318, 380), "gap_1": box(300, 392, 318, 560),
                                            "gap_2": box(130, 420, 148, 560)})   # far: bay and magnet
    scene = Scene(components=comps, gaps=gaps, image_size=(h, w))

    def named(cfg=None):
        return {p.args[0]: frozenset(p.args[1:]) for p in derive(scene, config=cfg, context=ctx).predicates
                if p.name == "gap_between"}

    grouped = named(RelationsConfig(gap_group_px=40))
    assert grouped["gap_0"] == grouped["gap_1"] == {"bay_0", "platter_0"}
    assert grouped["gap_2"] == {"bay_0", "magnet_0"}
    alone = named()
    assert alone["gap_1"] == {"bay_0", "magnet_0"} and alone["gap_0"] == {"bay_0", "platter_0"}
    assert alone["gap_2"] == {"bay_0", "magnet_0"}


def _upscaled(scene, outlines, k):
    """The same scene photographed at k times the resolution."""
    h, w = scene.image_size
    comps = [Component.from_mask(cv2.resize(c.mask.astype(np.uint8), (w * k, h * k), interpolation=cv2.INTER_NEAREST) > 0,
                                 id=c.id, label=c.label, height_m=c.height_m) for c in scene.components]
    screws = [sc.replace(center_xy=tuple(np.asarray(sc.center_xy) * k), radius_px=sc.radius_px * k) for sc in scene.screws]
    wires = [wi.replace(polylines=[p * k for p in wi.polylines], width_px=wi.width_px * k,
                        endpoints_xy=np.asarray(wi.endpoints_xy) * k, length_px=wi.length_px * k) for wi in scene.wires]
    big = scene.replace(components=comps, screws=screws, wires=wires, image_size=(h * k, w * k))
    return big, {g: o * k for g, o in outlines.items()}


def test_the_same_framing_at_another_resolution_gives_the_same_relations():
    scene, _, outlines = drive_scene(7)
    names = ("screw_fastens", "contains", "next_to", "gap_between", "wire_connects", "above")
    big_scene, big_outlines = _upscaled(scene, outlines, 3)
    for cfg in (RelationsConfig(), RelationsConfig(next_to_px=70), RelationsConfig(next_to_px=55)):
        small = predicate_set(derive(scene, config=cfg, context=PredicateContext(gap_outlines_px=outlines)).predicates, names)
        big = predicate_set(derive(big_scene, config=cfg, context=PredicateContext(gap_outlines_px=big_outlines)).predicates, names)
        assert big == small
    # in pixels of each image instead, a 3x photo reads the parts as three times closer
    cfg = RelationsConfig(next_to_px=70, reference_px=None)
    small = predicate_set(derive(scene, config=cfg).predicates, ("next_to",))
    big = predicate_set(derive(big_scene, config=cfg).predicates, ("next_to",))
    assert big < small


def test_screw_fastens_falls_back_to_the_part_under_most_of_the_ring():
    """A found lid mask falls short of the lid's edge where a lid screw sits (the model rounds the
    lid's corners): no part covers half the ring, and the screw still fastens the lid (the part under
    most of it), not nothing."""
    h, w = 400, 500
    lid = np.zeros((h, w), bool)
    lid[40:360, 40:460] = True
    found = np.zeros((h, w), bool)
    found[66:336, 66:436] = True  # 26 px short of the lid's edge
    screws = [Screw(id="edge", score=0.9, center_xy=(58, 150), radius_px=9),  # on the strip: ~20 % of its ring found
              Screw(id="middle", score=0.9, center_xy=(250, 200), radius_px=9),
              Screw(id="table", score=0.9, center_xy=(10, 200), radius_px=5)]  # nothing under it
    truth = derive(Scene(components=[Component.from_mask(lid, id="lid_0", label="lid")], screws=screws,
                         image_size=(h, w)))
    assert {p.args for p in truth.predicates if p.name == "screw_fastens"} == {("edge", "lid_0"), ("middle", "lid_0")}
    seen = Scene(components=[Component.from_mask(found, id="lid_0", label="lid")], screws=screws, image_size=(h, w))
    got = {p.args: p for p in derive(seen).predicates if p.name == "screw_fastens"}
    assert set(got) == {("edge", "lid_0"), ("middle", "lid_0")}
    assert got[("edge", "lid_0")].params.get("fallback") and not got[("middle", "lid_0")].params.get("fallback")
    assert got[("edge", "lid_0")].score < got[("middle", "lid_0")].score
    assert ("blocked_by", "lid_0", "edge") in predicate_set(derive(seen).predicates, ("blocked_by",))
    off = derive(seen, config=RelationsConfig(fastens_fallback_share=1.0))
    assert {p.args for p in off.predicates if p.name == "screw_fastens"} == {("middle", "lid_0")}


def _ring_share(mask: np.ndarray, xy: tuple[float, float], r: float) -> float:
    """Share of the fastening ring (1.1 r .. 1.1 r + 5 px) on ``mask``, sampled finely."""
    t = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    rr = np.linspace(1.1 * r, 1.1 * r + 5, 6)
    x = (xy[0] + rr[:, None] * np.cos(t)).astype(int)
    y = (xy[1] + rr[:, None] * np.sin(t)).astype(int)
    return float(mask[y, x].mean())


def test_screw_fastens_takes_the_part_lying_on_the_others_from_a_quarter_of_the_ring():
    """Where a found mask is cut short around a screw, the part it holds covers less than half the
    ring: a magnet's ear the head nearly fills (the bay's floor all round it), a board's corner whose
    found mask stops at a diagonal (the bay's frame mask takes the corner). From a quarter of the ring
    on, the part with the smaller convex outline is the one the screw holds down, even where the bay
    shows fewer pixels than the board inside it; a part under a tenth of the ring is not."""
    h, w = 600, 800
    # a board inside the bay's frame: the frame shows fewer pixels than the board
    bay = np.zeros((h, w), bool)
    bay[20:580, 20:780] = True
    board = np.zeros((h, w), bool)
    board[60:540, 60:740] = True
    ys, xs = np.mgrid[:h, :w]
    board &= xs + ys > 60 + 60 + 45  # the found corner stops at a diagonal through the corner screw
    bay &= ~board
    # a magnet lying on the board, whose ear the found mask left out
    magnet = np.zeros((h, w), bool)
    magnet[250:350, 300:450] = True
    board &= ~magnet
    screws = [Screw(id="corner", score=0.9, center_xy=(82, 82), radius_px=12),
              Screw(id="ear", score=0.9, center_xy=(458, 300), radius_px=12),  # just beyond the magnet's end
              Screw(id="frame", score=0.9, center_xy=(48, 300), radius_px=8)]  # on the bay, beside the board
    comps = [Component.from_mask(bay, id="bay_0", label="bay"), Component.from_mask(board, id="pcb_0", label="pcb"),
             Component.from_mask(magnet, id="magnet_0", label="magnet")]
    assert bay.sum() < board.sum()
    assert 0.25 < _ring_share(board, (82, 82), 12) < 0.5 < _ring_share(bay, (82, 82), 12)
    assert 0.25 < _ring_share(magnet, (458, 300), 12) < 0.5 < _ring_share(board, (458, 300), 12)
    assert 0 < _ring_share(board, (48, 300), 8) < 0.1
    got = {p.args for p in derive(Scene(components=comps, screws=screws, image_size=(h, w))).predicates
           if p.name == "screw_fastens"}
    assert got == {("corner", "pcb_0"), ("ear", "magnet_0"), ("frame", "bay_0")}
    # with the old half-ring rule, both go to the part under most of the ring
    half = derive(Scene(components=comps, screws=screws, image_size=(h, w)), config=RelationsConfig(fastens_share=0.5))
    assert {p.args for p in half.predicates if p.name == "screw_fastens"} == {
        ("corner", "bay_0"), ("ear", "pcb_0"), ("frame", "bay_0")}
