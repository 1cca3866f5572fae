"""Benchmark of reclaim.lcd on simulated TVs: time per TV and the errors against the truth.

Prints one JSON line: the median / max computation time of plan() per TV (both passes, the
geometry and the path), the largest edge, W and H errors over all the TVs with a path, how many
of them got a path, and how the rule cases came out (misplaced, doubly damaged, singly damaged).

    .venv/bin/python benchmarks/bench_lcd.py [--n 200] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from reclaim.lcd import CORNERS, plan, plan_tv, simulate_scan


def random_tv(rng: np.random.Generator, **kw):
    w = rng.uniform(350, 1400)
    h = rng.uniform(0.5, 0.7) * w
    h = min(max(h, 220.0), 950.0)
    f = rng.uniform(14, 50)
    frames = tuple(float(np.clip(f + rng.normal(0, 1.5), 12, 58)) for _ in range(4))
    return simulate_scan(rng, width_mm=w, height_mm=h, frame_widths=frames,
                         thickness_mm=rng.uniform(35, 110), recess_mm=rng.uniform(3.5, 12),
                         noise_mm=rng.uniform(0.3, 1.0), bezel=str(rng.choice(["plain", "round", "bumps"])),
                         **kw)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    plan(*random_tv(rng).scans["top-right"])  # warm-up (imports)
    times, edge_err, w_err, h_err, z_err, ok = [], [], [], [], [], 0
    z_within_3sigma = 0
    n_edges = 0
    for _ in range(args.n):
        tv = random_tv(rng)
        corner = CORNERS[int(rng.integers(0, 2))]
        t0 = time.perf_counter()
        res = plan(*tv.scans[corner])
        times.append(time.perf_counter() - t0)
        if not res.ok:
            continue
        ok += 1
        for s, p in res.passes[corner].items():
            truth = tv.truth["edges"][corner][str(s)]
            for e in p.edges:
                err = abs(e.position_mm - truth[e.name])
                edge_err.append(err)
                n_edges += 1
                z_within_3sigma += err <= 3 * e.sigma_mm
        w_err.append(abs(res.geometry.width_mm - tv.truth["width_mm"]))
        h_err.append(abs(res.geometry.height_mm - tv.truth["height_mm"]))
        z_err.append(abs(res.geometry.screen_z_mm - tv.truth["screen_z_mm"]))
    n_rule = max(args.n // 4, 10)
    misplaced = sum(not plan(*random_tv(rng, offset_mm=rng.uniform(4, 40)).scans[CORNERS[i % 2]]).ok
                    for i in range(n_rule))
    manual = sum(plan_tv(random_tv(rng, damaged=CORNERS).scans).mode == "manual" for _ in range(n_rule))
    alt = sum(plan_tv(random_tv(rng, damaged=(CORNERS[0],)).scans).corner == CORNERS[1] for _ in range(n_rule))
    out = {
        "benchmark": "lcd", "tvs": args.n, "seed": args.seed,
        "time_ms_median": round(1e3 * float(np.median(times)), 3),
        "time_ms_max": round(1e3 * float(np.max(times)), 3),
        "with_path": ok,
        "edge_err_mm_max": round(float(np.max(edge_err)), 3),
        "edge_err_mm_p95": round(float(np.percentile(edge_err, 95)), 3),
        "edges_within_3sigma": round(z_within_3sigma / max(n_edges, 1), 4),
        "width_err_mm_max": round(float(np.max(w_err)), 3),
        "height_err_mm_max": round(float(np.max(h_err)), 3),
        "screen_z_err_mm_max": round(float(np.max(z_err)), 3),
        "misplaced_refused": f"{misplaced}/{n_rule}",
        "doubly_damaged_manual": f"{manual}/{n_rule}",
        "top_right_damaged_used_bottom_left": f"{alt}/{n_rule}",
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
