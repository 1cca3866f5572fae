"""``reclaim synth``: render synthetic scenes with exact ground truth to a folder.

    reclaim synth --family hdd --count 2000 --seed 7 --size 1382x986 --out data/synth
    reclaim synth --count 10 --stage lid_off --lighting lamp --out /tmp/s --formats images,truth

Sample ``i`` is rendered from ``numpy.random.default_rng([seed, i])``, so any sample can be
re-rendered alone and the set does not depend on how it was split into runs.
"""

from __future__ import annotations

from pathlib import Path

import typer

__all__ = ["register", "parse_size"]


def parse_size(text: str) -> tuple[int, int]:
    """``"1382x986"`` -> (1382, 986); raises InputError otherwise."""
    from ..errors import InputError

    parts = text.lower().replace("*", "x").split("x")
    try:
        w, h = (int(p) for p in parts)
    except ValueError as exc:
        raise InputError(f"--size: expected WIDTHxHEIGHT such as 1382x986, found {text!r}") from exc
    return w, h


def register(app: typer.Typer) -> None:
    """Add the ``synth`` command to ``app``."""

    @app.command("synth")
    def synth(
        out: Path = typer.Option(..., "--out", help="output folder"),
        family: str = typer.Option("hdd", "--family", help="device family: hdd, gpu (graphics cards), or board "
                                  "(screws of every type)"),
        count: int = typer.Option(10, "--count", min=1, help="number of scenes"),
        seed: int = typer.Option(0, "--seed", help="base seed (sample i uses default_rng([seed, i]))"),
        size: str = typer.Option("1382x986", "--size", help="image size WIDTHxHEIGHT"),
        stage: str | None = typer.Option(None, "--stage", help="disassembly stage; random when omitted"),
        lighting: str | None = typer.Option(None, "--lighting", help="soft, lamp or bright; random when omitted"),
        start: int = typer.Option(0, "--start", min=0, help="index of the first sample"),
        formats: str | None = typer.Option(None, "--formats", help="comma list of outputs (default all)"),
        overwrite: bool = typer.Option(False, "--overwrite", help="write into a folder holding a set"),
        progress: bool = typer.Option(True, "--progress/--no-progress", help="show a progress bar"),
        sequence: bool = typer.Option(False, "--sequence", help="each scene a disassembly sequence of one drive "
                                      "(lid on, lid off, screws out, magnet moved, platter removed, failed action); "
                                      "truth ids stay the same across its looks"),
    ) -> None:
        """Render COUNT synthetic scenes (image, depth, cloud, masks, truth, crops, COCO/VIA)."""
        import numpy as np
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        from ..errors import InputError
        from ..synth.render import FAMILIES, STAGES, render_scene
        from ..synth.writer import SampleWriter

        if family not in FAMILIES:
            raise InputError(f"--family: expected one of {', '.join(FAMILIES)}, found {family!r}")
        if stage is not None and stage not in STAGES[family]:
            raise InputError(f"--stage: expected one of {', '.join(STAGES[family])}, found {stage!r}")
        if sequence and family != "hdd":
            raise InputError(f"--sequence: disassembly sequences are rendered for hard drives, not {family!r}")
        wh = parse_size(size)
        fm = None if formats is None else {f.strip() for f in formats.split(",") if f.strip()}
        writer = SampleWriter(out, formats=fm, overwrite=overwrite)
        from ..memory import retain_freed_memory

        retain_freed_memory()  # a batch: freed image buffers are reused, not mapped and zero-filled again
        cols = (TextColumn("synth"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
        with Progress(*cols, disable=not progress, transient=False) as bar:
            task = bar.add_task("synth", total=count)
            for i in range(start, start + count):
                rng = np.random.default_rng([seed, i])
                if sequence:
                    from ..synth.sequence import render_sequence

                    seq_seed = int(rng.integers(2**31))
                    for f in render_sequence(seq_seed, size=wh, lighting=lighting):
                        meta = {**f.truth.metadata, "seed": [seed, i], "sequence_seed": seq_seed,
                                "sequence_step": f.step.name, "timestamp": f.observation.timestamp}
                        writer.write(f.observation, f.truth.replace(metadata=meta),
                                     name=f"{family}_seq{i:06d}_{f.meta['index']}_{f.step.name}")
                    bar.advance(task)
                    continue
                obs, truth = render_scene(rng, family, size=wh, stage=stage, lighting=lighting)
                truth = truth.replace(metadata={**truth.metadata, "seed": [seed, i]})
                writer.write(obs, truth, name=f"{family}_{i:06d}")
                del obs, truth
                bar.advance(task)
        index = writer.close()
        what = "disassembly sequences" if sequence else "scenes"
        typer.echo(f"wrote {count} {what} to {out} ({index.name})")
