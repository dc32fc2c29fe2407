"""Leaf module (any layer may use it): the one-line text progress bar of long batches."""

from __future__ import annotations

from typing import TextIO


def progress_bar(label: str, done: int, total: int, stream: TextIO) -> None:
    """Redraw ``label [####....] done/total`` on ``stream`` (a newline once done == total).

    Args:
        label: the text before the bar.
        done: items finished.
        total: items in all (> 0).
        stream: where to draw (a text stream, usually stderr).
    """
    width = 30
    filled = int(width * done / total)
    stream.write(f"\r{label} [{'#' * filled}{'.' * (width - filled)}] {done}/{total}")
    if done == total:
        stream.write("\n")
    stream.flush()
