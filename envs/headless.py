"""Headless set-up: draw without a display. The command-line entry points call :func:`headless`.

highway-env renders through pygame (SDL); with ``SDL_VIDEODRIVER=offscreen`` it draws real frames
without a display (with ``dummy`` its frames are black). matplotlib draws files with the ``Agg``
backend. Both are set only where the user has not chosen otherwise, and library code never calls
``matplotlib.use``, so importing the project does not change a notebook's backend.
"""
from __future__ import annotations

import os


def headless(matplotlib: bool = True) -> None:
    """Default ``SDL_VIDEODRIVER`` to ``offscreen`` (and ``MPLBACKEND`` to ``Agg``) unless already set."""
    os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
    if matplotlib:
        os.environ.setdefault("MPLBACKEND", "Agg")
