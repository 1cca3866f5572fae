"""Screws: head types and bits (``types``); candidates and classifiers land here next."""

from .types import HEAD_TYPES, HeadType, bit_for, head_type

__all__ = ["HEAD_TYPES", "HeadType", "bit_for", "head_type"]
