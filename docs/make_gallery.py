"""Render the pictures of ``docs/gallery/`` (docs/synth.md) from fixed seeds.

    .venv/bin/python docs/make_gallery.py [--out docs/gallery]

Each stage of each family under two or three room lights, the truth and depth map of one drive,
and a disassembly sequence; 1382x986 renders, downscaled, as JPEG (quality 90). The same seeds give the same pictures.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from reclaim.synth import render_scene
from reclaim.synth.render import STAGES
from reclaim.synth.sequence import render_sequence
from reclaim.viz.overlay import draw_overlay

LIGHTS = ("soft", "lamp", "bright")


def _save(path: Path, rgb: np.ndarray, width: int) -> None:
    h = int(round(rgb.shape[0] * width / rgb.shape[1]))
    small = cv2.resize(rgb, (width, h), interpolation=cv2.INTER_AREA)
    cv2.imwrite(str(path), cv2.cvtColor(small, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 90])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "gallery")
    ap.add_argument("--seed", type=int, default=20)
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    for family, width in (("hdd", 600), ("gpu", 690)):
        stages = STAGES[family]
        for i, stage in enumerate(stages):
            for j, light in enumerate(LIGHTS):
                obs, truth = render_scene(np.random.default_rng([a.seed, i, j]), family, stage=stage, lighting=light,
                                          cloud=False)
                _save(a.out / f"{family}_{stage}_{light}.jpg", obs.rgb, width)
                if family == "hdd" and stage == "lid_off" and light == "soft":
                    _save(a.out / "hdd_lid_off_truth.jpg", draw_overlay(obs.rgb, truth, legend=False), width)
                    d = np.nan_to_num(np.asarray(obs.depth, np.float32), nan=0.0)
                    valid = d > 0
                    lo, hi = np.percentile(d[valid], [1, 99]) if valid.any() else (0.0, 1.0)
                    g = np.clip((d - lo) / max(hi - lo, 1e-6) * 255, 0, 255).astype(np.uint8)
                    vis = cv2.cvtColor(cv2.applyColorMap(255 - g, cv2.COLORMAP_VIRIDIS), cv2.COLOR_BGR2RGB)
                    vis[~valid] = 0
                    _save(a.out / "hdd_lid_off_depth.jpg", vis, width)
    frames = render_sequence(a.seed, cloud=False)
    tiles = []
    for f in frames:
        t = cv2.resize(f.observation.rgb, (400, 285), interpolation=cv2.INTER_AREA)
        cv2.putText(t, f.step.name, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2, cv2.LINE_AA)
        tiles.append(t)
    while len(tiles) % 3:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.concatenate(tiles[k:k + 3], axis=1) for k in range(0, len(tiles), 3)]
    cv2.imwrite(str(a.out / "hdd_sequence.jpg"), cv2.cvtColor(np.concatenate(rows, axis=0), cv2.COLOR_RGB2BGR),
                [cv2.IMWRITE_JPEG_QUALITY, 90])
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
