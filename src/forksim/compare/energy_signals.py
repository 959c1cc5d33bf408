"""The energy budget's and the force balance's inputs, from a ride's telemetry, as `Signals.extra`
arrays (forksim.compare.signals pairs the rows; forksim.compare.energy_metrics reads them).

The force balance is on the fork's lower leg (lowers and front wheel), step by step:
forksim.metrics.energy.axial_force_balance_n. The damper's own store (its gas, oil and film; a
lockout's oil column; the rigid fork's lock) is counted as stored energy, not dissipation.
"""

from __future__ import annotations

import json

import numpy as np

from forksim.constants import G_M_S2
from forksim.metrics import energy as E

#: Signals.extra keys: the /energy fields under their own names, and these.
FRICTION = "fork_friction_force_n"
SPRING_ENERGY = "fork_spring_energy_j"
DAMPER_STORED = "damper_stored_j"
FORCE_BALANCE = "axial_force_balance_n"
FORCE_APPLIED = "axial_force_applied_n"


def energy_channels(tel: dict, config, k: slice, f: slice, model, metadata=None) -> dict[str, np.ndarray]:
    """The budget's and the force balance's inputs as Signals.extra arrays: the /energy fields
    from the kernel rows `k`, the fork's friction and stored energy and the damper's store from
    the fork rows `f` (signals_from_telemetry's pairing), the force balance of each fork row's step
    (the fork's slide axis and lower mass from `model`, the ride's compiled MjModel; the damper's
    parameters from the ride's `metadata` where it has them, so a params file gone since the ride
    is not read again).
    Empty when the telemetry has no /energy channel (a log from before it)."""
    from forksim.bike import kernel as kn

    if "/energy" not in tel:
        return {}
    en, fork, tire, bike = tel["/energy"], tel["/fork"], tel["/tire"], tel["/bike"]
    out = {name: np.asarray(en[name][k], dtype=float) for name in kn.ENERGY_FIELDS}
    out[FRICTION] = np.asarray(fork["friction_force_n"][f], dtype=float)
    out[SPRING_ENERGY] = np.asarray(fork["spring_energy_j"][f], dtype=float)
    from forksim.fork.coupling import predicts, trapezoid_rows

    damper = _damper(config, metadata)      # once: the store and the applied force both read it
    out[DAMPER_STORED] = _damper_stored(tel, f, damper)
    axis, lower_mass = _fork_geometry(model)
    balance = E.axial_force_balance_n(tire["front_force_x_n"], tire["front_force_z_n"], bike["front_hub_vx_m_s"],
                                      bike["front_hub_vz_m_s"], bike["pitch_rad"], axis[0], axis[1], lower_mass,
                                      config.dt_s, G_M_S2)
    out[FORCE_BALANCE] = balance[f]     # step n's balance with fork row n: the step that ends at its instant
    trapezoid = trapezoid_rows(damper, fork["rate_m_s"]) if predicts(damper) else None
    out[FORCE_APPLIED] = E.applied_axial_force_n(fork["force_n"], fork["damper_force_n"], trapezoid)[f]
    return out


def _damper(config, metadata=None):
    """The ride's damper, made again from its config: the params table the ride's metadata recorded
    where it has one (a params file gone since the ride is not read again)."""
    from forksim.fork.registry import make_damper

    table = config.params          # None: the named set's defaults
    if table is not None and metadata is not None and "params" in metadata.get("damper", {}):
        table = json.loads(metadata["damper"]["params"])     # what the file held (make_damper's table)
    return make_damper(config.fork, table)


def _damper_stored(tel: dict, f: slice, damper) -> np.ndarray:
    """The damper's store at each fork row: the auto-tuning damper's from its state, a damper that
    logs `stored_energy_j` (the lockouts' oil column, the rigid fork's lock) that, else none."""
    dmp, fork = tel["/damper"], tel["/fork"]
    n = np.asarray(fork["travel_m"][f]).size
    if "stored_energy_j" in dmp:
        return np.asarray(dmp["stored_energy_j"][f], dtype=float)
    if all(name in dmp for name in ("p_b_pa", "p_l_pa", "p_u_pa", "p_t_pa", "x_s_m", "v_s_m_s")):
        return E.auto_damper_stored_j(damper.params, fork["travel_m"][f], dmp["p_b_pa"][f], dmp["p_l_pa"][f],
                                      dmp["p_u_pa"][f], dmp["p_t_pa"][f], dmp["x_s_m"][f], dmp["v_s_m_s"][f])
    return np.zeros(n)


def _fork_geometry(m) -> tuple[tuple[float, float], float]:
    """The slide axis in the frame (x, z) and the mass below the fork (lowers + wheel)."""
    axis = m.jnt_axis[m.joint("fork").id]
    return (float(axis[0]), float(axis[2])), float(m.body_subtreemass[m.body("fork_lowers").id])
