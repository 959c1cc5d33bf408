"""Progress bars: one rule for every long loop's bar (a ride's steps, the comparison's and a
sweep's rides, the bicycle's linearisations, a video's frames, a calibration's runs).

On stderr, so stdout stays the verb's output (a summary, JSON), and only when stderr is a
terminal (tqdm's own rule, `disable=None`): a bar redraws its line with carriage returns, which
in a file (`2>err.txt`) or a pipe are fragments before the one error line, not a bar. Erased when
closed, however the loop ends (`leave=False`): an interrupt's or an error's one stderr line then
stands alone, not after a half-drawn bar (tests/cli/test_exit_status.py). tqdm is imported when a
bar is made.
"""

from __future__ import annotations

import sys
from typing import Any, Iterable


def bar(iterable: Iterable | None = None, *, enabled: bool | None, **kwargs: Any):
    """A tqdm bar over `iterable` (or one updated by hand): drawn when `enabled` (True; None, an
    older spelling, is the same) and stderr is a terminal; never when `enabled` is False (the
    verbs' --no-progress, the API's progress=False). `kwargs` are tqdm's (total, desc, unit, ...).
    A bar not drawn still counts (update, close) and writes nothing."""
    from tqdm import tqdm

    return tqdm(iterable, file=sys.stderr, leave=False, disable=True if enabled is False else None, **kwargs)
