"""Warnings surfcli gives about a render that worked but may not be what was meant.

They are Python warnings of the class :class:`SurfcliWarning`, so the
Python API reports them the usual way (``warnings.catch_warnings``,
``-W error``); the command line prints each as one ``warning: ...`` line on
stderr and silences every other Python warning unless ``--debug`` is given.
"""

from __future__ import annotations

import warnings


class SurfcliWarning(UserWarning):
    """Something surfcli did differently from what the input seems to ask (one line of text)."""


def warn(message: str) -> None:
    """Issue a :class:`SurfcliWarning` pointing at the caller of the public API."""
    warnings.warn(message, SurfcliWarning, stacklevel=3)
