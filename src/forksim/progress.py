"""Progress bars: one rule for every long loop's bar (a ride's steps, the comparison's and a
sweep's rides, the bicycle's linearisations, a video's frames, a calibration's runs).

On stderr, so stdout stays the verb's output (a summary, JSON); erased when closed, however the
loop ends (`leave=False`): an interrupt's or an error's one stderr line then stands alone, not
after a half-drawn bar (tests/cli/test_exit_status.py). tqdm is imported when a bar is made.
"""

from __future__ import annotations

import sys
from typing import Any, Iterable


def bar(iterable: Iterable | None = None, *, enabled: bool | None, **kwargs: Any):
    """A tqdm bar over `iterable` (or one updated by hand), drawn when `enabled` (None: tqdm's
    own choice, drawn only on a terminal); `kwargs` are tqdm's (total, desc, unit, ...)."""
    from tqdm import tqdm

    return tqdm(iterable, file=sys.stderr, leave=False, disable=None if enabled is None else not enabled, **kwargs)
