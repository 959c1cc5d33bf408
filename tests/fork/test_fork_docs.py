"""The fork's docs say what the code ships: the built-in damper names (the registry's), the passive
dampers' coefficients (their params' defaults) and the stop rule a comparison quotes (the kernel's)."""

import pathlib
import re

import pytest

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


@pytest.fixture(scope="module")
def setups():
    """The setups the ride builds: the plain (linear) fork standing, seated, and the auto fork."""
    from forksim.bike.config import RideConfig
    from forksim.bike.setup import Ride

    return {name: Ride(RideConfig(terrain="flat", planar=True, **kw)) for name, kw in (
        ("plain", {"fork": "linear"}), ("seated", {"fork": "linear", "posture": "seated"}),
        ("auto", {"fork": "auto"}))}


PSI_PA = 6894.757  # 1 psi (lbf/in^2) in Pa


def _flat(name: str) -> str:
    return " ".join((DOCS / name).read_text().split())


def _charge_text(spring) -> str:
    p = spring.pressure_gauge_pa
    pa = f"{round(p):,}".replace(",", " ")
    return f"{p / 1e5:.2f} bar ({p / PSI_PA:.1f} psi, {pa} Pa gauge)"


def test_section_3_gives_the_spring_the_ride_sets_up(setups):
    text = _flat("fork.md")
    plain, auto = setups["plain"], setups["auto"]
    assert f"**{_charge_text(plain.spring)}**" in text
    travels = (0, 10, 30, 60, 90, 120)
    forces = " / ".join(f"{float(plain.spring.force_n(x / 1e3)):.0f}" for x in travels)
    assert f"**{forces} N**" in text
    bike_kg = plain.static["total_mass_kg"] - plain.config.rider_mass_kg
    assert f"{plain.static['fork_load_n']:.1f} N for the default 75 kg rider on the {bike_kg:.1f} kg bike" in text
    assert f"bottom-out {plain.spring.force_n(0.12) / plain.spring.force_n(0.03):.1f}x the sag force" in text
    assert f"{plain.static['unsprung_mass_kg']:.1f} kg of unsprung front end" in text
    # the auto fork: its gas's share, its charge and chamber, its spring alone, the match
    auto.damper.reset(0.03)
    gas_sag = float(auto.damper.force_n())
    auto.damper.reset(0.12)
    gas_full = float(auto.damper.force_n())
    assert f"gas carries {gas_sag:.0f} N at sag and {gas_full:.0f} N at full travel" in text
    assert f"**{_charge_text(auto.spring)}**" in text
    assert (f"{auto.spring.positive_volume_m3 * 1e6:.1f} cm^3 positive chamber (the plain fork's: "
            f"{plain.spring.positive_volume_m3 * 1e6:.1f} cm^3") in text
    alone = " / ".join(f"{float(auto.spring.force_n(x / 1e3)):.0f}" for x in travels)
    assert f"its air spring alone gives {alone} N" in text
    assert f"within {abs(auto.setup_match.max_residual_n):.0f} N over the stroke" in text
    # section 2's axial load is the same one
    assert f"the {plain.static['fork_load_n']:.0f} N of section 2" in text


def test_the_bike_doc_gives_the_seated_front_share_and_where_the_seated_fork_sits(setups):
    from forksim.bike.setup import SETUP_POSTURE

    text = _flat("bike.md")
    standing, seated = setups["plain"], setups["seated"]
    assert SETUP_POSTURE == "standing" and "standing in the attack position" in text
    assert f"puts {100 * standing.static['front_share']:.0f} % of the static weight on the front" in text
    assert (f"the front wheel carries {100 * seated.static['front_share']:.1f} % (front share "
            f"{seated.static['front_share']:.3f}), the fork {seated.static['fork_load_n']:.1f} N along its axis "
            f"instead of {standing.static['fork_load_n']:.1f} N") in text
    sits = seated.travel0_m
    assert f"**{sits * 1e3:.1f} mm ({100 * sits / seated.config.travel_m:.0f} % of the travel)**" in text
    assert seated.spring == standing.spring            # one setup, made standing
