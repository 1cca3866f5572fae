"""Pictures and reports: overlays (OpenCV), HTML report, Rerun export."""

from .overlay import draw_overlay, label_color

__all__ = ["draw_overlay", "label_color"]
