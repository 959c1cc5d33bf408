"""The command's environment for the libraries it drives, set before any of them loads.

matplotlib keeps its configuration and font cache under MPLCONFIGDIR, else
$XDG_CONFIG_HOME/matplotlib or ~/.config/matplotlib; where that cannot be made (HOME unset, or
a home that cannot be written: a service account, a read-only container) it warns on stderr, two
lines, and uses a temporary folder each run. The command then points it at a folder of its own
in the system's temporary folder instead, as forksim.jit does for numba's cache, so a plotting
verb's output stays its one line. A user's own MPLCONFIGDIR is kept.
"""

from __future__ import annotations

import os


def _can_make(folder: str) -> bool:
    """Whether `folder` exists as a writable folder or can be made."""
    probe = folder
    while not os.path.exists(probe):
        parent = os.path.dirname(probe)
        if parent == probe:
            return False
        probe = parent
    return os.path.isdir(probe) and os.access(probe, os.W_OK | os.X_OK)


def matplotlib_config() -> None:
    """Set MPLCONFIGDIR where matplotlib's own choice cannot be written (module docstring)."""
    if os.environ.get("MPLCONFIGDIR"):
        return
    home = os.path.expanduser("~")
    config = os.environ.get("XDG_CONFIG_HOME") or os.path.join(home, ".config")
    if home != "~" and _can_make(os.path.join(config, "matplotlib")):
        return
    import tempfile

    try:
        folder = os.path.join(tempfile.gettempdir(), f"forksim-{os.getuid()}", "matplotlib")
        os.makedirs(folder, mode=0o700, exist_ok=True)
    except (OSError, FileNotFoundError):
        return              # matplotlib's own fallback, and its warning
    os.environ["MPLCONFIGDIR"] = folder
