"""Shipped weights: fp16 safetensors, each with a JSON model card beside it.

``src/reclaim/weights/NAME.safetensors`` holds the tensors (floating point stored as fp16, to keep
the package small) and ``NAME.json`` the model card: what the model does, its architecture and
input, its classes, the data it was trained on (and the credits its licence asks for), how it was
trained and what it measured. :func:`load_weights` returns float32 tensors and the card; a missing
or corrupt file raises :class:`~reclaim.errors.ModelError` naming it.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from ..errors import ModelError, require

__all__ = ["WEIGHTS_DIR", "shipped", "save_weights", "load_weights", "weights_hash", "REQUIRED_CARD_KEYS"]

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"
REQUIRED_CARD_KEYS = ("name", "task", "architecture", "input", "classes", "training", "metrics", "license")


def shipped(name: str) -> Path:
    """Path of the shipped weights ``name`` (``screws``, ``components``, ``wires``...).

    Raises:
        ModelError: when this install has no such weights.
    """
    path = WEIGHTS_DIR / f"{name}.safetensors"
    if not path.is_file():
        have = sorted(p.stem for p in WEIGHTS_DIR.glob("*.safetensors"))
        raise ModelError(f"{path}: no shipped weights named {name!r} (shipped: {', '.join(have) or 'none'}); "
                         "train them with `reclaim train ...` or pass a weights file")
    return path


def weights_hash(path: str | Path) -> str:
    """The first 12 hex digits of the file's SHA-256 (the model version in reports)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()[:12]


def save_weights(state: dict[str, Any], path: str | Path, card: dict[str, Any], *, fp16: bool = True) -> Path:
    """Write ``state`` (a torch state dict) as safetensors and ``card`` as JSON beside it, atomically.

    Floating-point tensors are stored as fp16 when ``fp16``; integer buffers stay as they are.
    """
    torch = require("torch", "ml")
    st = require("safetensors.torch", "ml")
    from ..io._atomic import atomic_path, atomic_write

    missing = [k for k in REQUIRED_CARD_KEYS if k not in card]
    if missing:
        raise ModelError(f"{path}: model card lacks {', '.join(missing)}")
    path = Path(path)
    tensors = {}
    for k, v in state.items():
        v = v.detach().cpu().contiguous()
        if fp16 and v.is_floating_point():
            v = v.to(torch.float16)
        tensors[k] = v
    with atomic_path(path) as tmp:
        st.save_file(tensors, str(tmp), metadata={"reclaim_card": card["name"]})
    card = dict(card, file=path.name, sha256_12=weights_hash(path))
    atomic_write(path.with_suffix(".json"), json.dumps(card, indent=2, sort_keys=False) + "\n")
    return path


def load_weights(path: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """Read weights written by :func:`save_weights`: (float32 state dict, model card).

    Raises:
        ModelError: the file or its card is missing or unreadable.
    """
    torch = require("torch", "ml")
    st = require("safetensors.torch", "ml")
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: weights file not found")
    try:
        tensors = st.load_file(str(path))
    except Exception as exc:
        raise ModelError(f"{path}: not a readable safetensors file ({exc})") from exc
    card_path = path.with_suffix(".json")
    card: dict[str, Any] = {}
    if card_path.is_file():
        try:
            card = json.loads(card_path.read_text())
        except (OSError, ValueError) as exc:
            raise ModelError(f"{card_path}: unreadable model card ({exc})") from exc
    state = {k: (v.to(torch.float32) if v.is_floating_point() else v) for k, v in tensors.items()}
    return state, card


def init_from(model: Any, path: str | Path, what: str) -> dict[str, Any]:
    """Load earlier weights into ``model`` to train on from them; returns their card.

    Raises:
        InputError: the weights do not fit the network (``what`` names it in the message).
    """
    from ..errors import InputError

    state, card = load_weights(path)
    try:
        model.load_state_dict(state)
    except RuntimeError as exc:
        raise InputError(f"{path}: weights do not fit the {what} ({exc})") from exc
    return card
