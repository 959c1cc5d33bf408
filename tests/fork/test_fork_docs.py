"""The fork's docs say what the code ships: the built-in damper names (the registry's), the passive
dampers' coefficients (their params' defaults) and the stop rule a comparison quotes (the kernel's)."""

import pathlib
import re

from forksim.bike.kernel import FLIPPED, STATUS_TEXT
from forksim.damper.passive import LinearParams, LockoutParams, TwoStageParams, two_stage_force
from forksim.fork.registry import DAMPER_NAMES

DOCS = pathlib.Path(__file__).resolve().parents[2] / "docs"


def _paragraph(text: str, start: str) -> str:
    i = text.index(start)
    return text[i:text.find("\n\n", i)]


def test_section_1_names_every_built_in_damper():
    names = set(re.findall(r"`([a-z-]+)`", _paragraph((DOCS / "fork.md").read_text(), "Built-in names")))
    assert set(DAMPER_NAMES) <= names, sorted(set(DAMPER_NAMES) - names)


def test_section_2_gives_the_coefficients_the_dampers_ship_with():
    text = (DOCS / "fork.md").read_text()
    assert f"default `c` = {LinearParams().damping_n_s_m:.0f} N s/m" in text
    p = TwoStageParams()
    assert re.search(rf"\| compression \| {p.compression_low_n_s_m:.0f} N s/m .*\| {p.compression_high_n_s_m:.0f} "
                     rf"N s/m", text)
    assert re.search(rf"\| rebound \| {p.rebound_low_n_s_m:.0f} N s/m .*\| {p.rebound_high_n_s_m:.0f} N s/m", text)
    speeds = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0)
    for side, sign in (("compression", 1.0), ("rebound", -1.0)):
        forces = " / ".join(f"{abs(float(two_stage_force(p, sign * v)[0])):.0f}" for v in speeds)
        assert f"{side} {forces} N" in " ".join(text.split()), (side, forces)
    assert f"open rebound circuit\n({LockoutParams().rebound_damping_n_s_m:.0f} N s/m" in text


def test_the_comparison_quotes_the_kernel_s_stop_rule():
    limit = re.search(r"\|pitch\| > \d+ deg", STATUS_TEXT[FLIPPED][1]).group(0)   # "|pitch| > 60 deg"
    text = " ".join((DOCS / "compare.md").read_text().split())
    assert "pitch past" not in text and f"the bike flipped, {limit}" in text
