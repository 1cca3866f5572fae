"""The training loop the learned blocks share: progress bar, checkpoints, resume, JSONL log.

:func:`fit` runs ``epochs`` epochs of ``step`` over ``batches(epoch)``. The optimizer comes from
``make_optimizer(phase)``, rebuilt whenever ``phase_of(epoch)`` changes (the thesis' recipe: a
frozen backbone first, then all layers with smaller learning rates for the early ones). Every
``ckpt_every`` steps and at each epoch end, ``OUT/last.ckpt`` receives the model, optimizer, phase,
epoch, step and history (atomically); a run started again with the same ``OUT`` resumes where it
stopped, skipping the batches of the interrupted epoch it has already seen (``batches`` must be
deterministic for a given epoch). ``OUT/train.jsonl`` logs one line per logged step and per epoch.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from ..errors import ModelError, require

__all__ = ["fit", "FitResult"]


class FitResult(dict):
    """What :func:`fit` returns: ``history`` (one dict per epoch), ``resumed_from`` and ``out``."""


def _save(path: Path, payload: dict[str, Any]) -> None:
    torch = require("torch", "ml")
    from ..io._atomic import atomic_path

    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def fit(model: Any, *, epochs: int, batches: Callable[[int], Iterable[Any]],
        step: Callable[[Any, Any], tuple[Any, dict[str, float]]],
        make_optimizer: Callable[[int], Any], phase_of: Callable[[int], int] = lambda e: 0,
        evaluate: Callable[[Any, int], dict[str, float]] | None = None,
        out: str | Path, resume: bool = True, ckpt_every: int = 200, log_every: int = 20,
        steps_per_epoch: int | None = None, desc: str = "train", progress: bool = True) -> FitResult:
    """Train ``model``; see the module docstring.

    Args:
        model: a torch module (put in train mode for each step, eval mode for ``evaluate``).
        epochs: total number of epochs (a resumed run goes on up to this number).
        batches: ``batches(epoch)`` yields the epoch's batches, the same ones for the same epoch.
        step: ``step(model, batch) -> (loss tensor, metrics)``; :func:`fit` does backward and the
            optimizer step.
        make_optimizer: ``make_optimizer(phase) -> optimizer`` (the phase sets what trains).
        phase_of: epoch -> phase.
        evaluate: ``evaluate(model, epoch) -> metrics`` after each epoch (validation).
        out: folder of ``last.ckpt`` and ``train.jsonl``.
        resume: go on from ``out/last.ckpt`` when it exists.
        ckpt_every: checkpoint every this many steps (and at each epoch end).
        log_every: log the running loss every this many steps.
        steps_per_epoch: for the progress bar's total.
        desc: progress-bar label.
        progress: show a progress bar (tqdm, on stderr).
    """
    torch = require("torch", "ml")
    tqdm = require("tqdm", "ml").tqdm
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt = out / "last.ckpt"
    log_path = out / "train.jsonl"
    start_epoch, start_step, history, resumed_from = 0, 0, [], None
    state = None
    if resume and ckpt.is_file():
        try:
            state = torch.load(ckpt, map_location="cpu", weights_only=False)
            model.load_state_dict(state["model"])
        except Exception as exc:
            raise ModelError(f"{ckpt}: cannot resume from this checkpoint ({exc}); delete it to start over") from exc
        start_epoch, start_step, history = state["epoch"], state["step"], state["history"]
        resumed_from = f"epoch {start_epoch} step {start_step}"
    phase = phase_of(start_epoch)
    opt = make_optimizer(phase)
    if state is not None and state.get("phase") == phase and state.get("optimizer") is not None:
        opt.load_state_dict(state["optimizer"])

    def log(rec: dict[str, Any]) -> None:
        with open(log_path, "a") as f:
            f.write(json.dumps(rec) + "\n")

    def checkpoint(epoch: int, step_i: int) -> None:
        _save(ckpt, {"model": model.state_dict(), "optimizer": opt.state_dict(), "phase": phase,
                     "epoch": epoch, "step": step_i, "history": history})

    for epoch in range(start_epoch, epochs):
        if phase_of(epoch) != phase:
            phase = phase_of(epoch)
            opt = make_optimizer(phase)
        skip = start_step if epoch == start_epoch else 0
        model.train()
        t0, run_loss, n_run, sums, n = time.time(), 0.0, 0, {}, 0
        bar = tqdm(total=steps_per_epoch, initial=skip, desc=f"{desc} {epoch + 1}/{epochs}", disable=not progress,
                   leave=False, dynamic_ncols=True)
        i = -1
        for i, batch in enumerate(batches(epoch)):
            if i < skip:
                continue
            loss, metrics = step(model, batch)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            lv = float(loss.detach())
            if lv != lv:
                raise ModelError(f"{desc}: the loss became NaN at epoch {epoch + 1}, step {i}")
            run_loss += lv
            n_run += 1
            n += 1
            for k, v in metrics.items():
                sums[k] = sums.get(k, 0.0) + float(v)
            bar.update(1)
            bar.set_postfix(loss=f"{run_loss / n_run:.4f}")
            if (i + 1) % log_every == 0:
                log({"epoch": epoch, "step": i + 1, "loss": run_loss / n_run, "phase": phase})
                run_loss, n_run = 0.0, 0
            if (i + 1) % ckpt_every == 0:
                checkpoint(epoch, i + 1)
        bar.close()
        rec = {"epoch": epoch + 1, "phase": phase, "steps": i + 1, "seconds": round(time.time() - t0, 1)}
        rec.update({k: v / max(n, 1) for k, v in sums.items()})
        if evaluate is not None:
            model.eval()
            with torch.no_grad():
                rec.update({f"val_{k}": v for k, v in evaluate(model, epoch).items()})
        history.append(rec)
        log(rec)
        checkpoint(epoch + 1, 0)
    return FitResult(history=history, resumed_from=resumed_from, out=str(out))
