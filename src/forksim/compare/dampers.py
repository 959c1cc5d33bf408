"""Which dampers the comparison rides, which it judges, and against whom.

Names are forksim.fork.registry's. The subjects are the auto-tuning fork in the two
readings of the paper's "0.05 s delay" (docs/damper.md): `auto` (calibrated to the lag of
the displacement peak) and `auto-onset` (to the piston starting to move at 0.05 s). Each
subject is judged against every other damper except the other subject; `auto-noqr` (the
QR valves held shut) is the ablation that shows what `auto`'s QR valves buy (auto-onset's
valve set differs, so against it the difference is not the QR valves' alone).

Tuned sets (`forksim compare --tuned`, forksim.sweep.tuning) ride as `<damper>-tuned`
(`linear-tuned`, `auto-tuned`, ...): the same damper with the parameters its tuning found.
The tuned subjects (`auto-tuned`, `auto-onset-tuned`) are judged tuned against tuned: against
every other tuned damper and the rigid fork (which has nothing to tune); the as-shipped
subjects keep the as-shipped opponents.
"""

from __future__ import annotations

#: Report order: the rigid fork (the zero of "what suspension costs"), the passive forks, the
#: electronic competitor, the subjects, the ablation. (A new registry damper is added here in its place.)
DAMPERS: tuple[str, ...] = ("rigid", "linear", "two-stage", "lockout", "electronic", "auto", "auto-onset",
                            "auto-noqr")
#: Dampers without a force-velocity curve, left out of the dyno (a rigid fork is a lock, not a damper).
NO_DYNO: tuple[str, ...] = ("rigid",)
SUBJECTS: tuple[str, ...] = ("auto", "auto-onset")
#: The ablation of `auto`'s QR valves: `auto` with them held shut (the same valve set otherwise).
ABLATION = "auto-noqr"
#: Dampers without sensors, valves or self-tuning: the conventional forks.
PASSIVE: tuple[str, ...] = ("rigid", "linear", "two-stage", "lockout")

#: The suffix of a tuned set's damper name (`linear-tuned`).
TUNED_SUFFIX = "-tuned"
#: The subjects with their tuned sets, in report order.
TUNED_SUBJECTS: tuple[str, ...] = tuple(s + TUNED_SUFFIX for s in SUBJECTS)


def is_tuned(name: str) -> bool:
    return name.endswith(TUNED_SUFFIX)


def tuned_name(base: str) -> str:
    """`linear` -> `linear-tuned`."""
    return base + TUNED_SUFFIX


def base_damper(name: str) -> str:
    """The registry damper a (possibly tuned) name rides: `linear-tuned` -> `linear`."""
    return name[:-len(TUNED_SUFFIX)] if is_tuned(name) else name


def is_subject(name: str) -> bool:
    return name in SUBJECTS or name in TUNED_SUBJECTS


def passive(name: str) -> bool:
    """A conventional fork (as shipped or tuned)."""
    return base_damper(name) in PASSIVE


#: Fixed colours, so every plot and the verdict matrix read the same way.
COLOURS = {"rigid": "#000000", "linear": "#1f77b4", "two-stage": "#ff7f0e", "lockout": "#7f7f7f",
           "electronic": "#2ca02c", "auto": "#d62728", "auto-onset": "#8c564b", "auto-noqr": "#9467bd"}


def opponents(subject: str, dampers) -> list[str]:
    """Whom `subject` is judged against among `dampers`: an as-shipped subject against every
    as-shipped damper but the subjects; a tuned subject against every tuned damper but the
    subjects, and the rigid fork (nothing to tune: the zero of what suspension costs)."""
    if is_tuned(subject):
        return [d for d in dampers if not is_subject(d) and (is_tuned(d) or d == "rigid")]
    return [d for d in dampers if not is_subject(d) and not is_tuned(d)]


def ablation(subject: str) -> str | None:
    """The subject's QR ablation: `auto-noqr` for `auto` alone. It rides `auto`'s valve set as
    shipped with the QR valves shut, so against `auto-onset` (another valve set) or a tuned set it
    would credit the QR valves with what the calibration changes."""
    return ABLATION if subject == "auto" else None


def electronic(subject: str) -> str:
    """The electronic competitor a subject is judged against (tuned against tuned)."""
    return tuned_name("electronic") if is_tuned(subject) else "electronic"


def colour(name: str, i: int) -> str:
    """The damper's colour; a tuned set's is its damper's, lightened halfway to white."""
    base = COLOURS.get(base_damper(name))
    if base is None:
        return f"C{i % 10}"
    if not is_tuned(name):
        return base
    rgb = [int(base[k:k + 2], 16) for k in (1, 3, 5)]
    return "#" + "".join(f"{(c + 255) // 2:02x}" for c in rgb)
