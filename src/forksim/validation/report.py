"""Speed sweep of a MuJoCo bicycle's lean/steer eigenvalues against the Whipple reference, and its plot.

`sweep` runs the linearization of `bicycle_stability` over a speed grid in two
ways -- "simulated" (the model's contacts and step, `mjd_transitionFD`,
log(z)/dt) and "stiff" (continuous-time Jacobian, contact time constant
lifted to the no-slip limit) -- and compares both with the linearized Whipple
model built from the same MJCF's masses and geometry (for the benchmark MJCF
that is Table 1 of Meijaard et al. 2007, so also with the paper's published
speeds and eigenvalues).
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Callable

import mujoco
import numpy as np

from forksim import outputs
from forksim import resources
from forksim.errors import ParameterError
from forksim.progress import bar as progress_bar
from forksim.validation import stability as bs
from forksim.validation import whipple


#: Contact time constant of the "stiff" (no-slip) linearization; 3e-5 s puts the side-slip
#: roots near -7e4 1/s and the Whipple roots within 0.05 % of the analytic ones (docs/validation.md).
STIFF_TIMECONST_S = 3e-5

#: Settling time at speed for a force tyre model: several relaxation times of its slip forces
#: (sigma / v = 0.15 m / 5 m/s = 0.03 s for the ride's tyre).
TYRE_SETTLE_S = 0.3

METHODS = {
    "simulated": bs.LinearizationOptions(method="discrete"),
    "stiff": bs.LinearizationOptions(method="continuous", stiff_contact_timeconst_s=STIFF_TIMECONST_S,
                                     fast_cutoff_1_s=500.0),
}


def _model_file(path: str | pathlib.Path) -> pathlib.Path:
    """`path` if it is a file; else the one-line ParameterError saying what it is instead."""
    path = pathlib.Path(path)
    if path.is_dir():
        raise ParameterError(f"model file '{path}' is a folder; give its MJCF scene, e.g. {path / 'scene.xml'}")
    if not path.is_file():
        raise ParameterError(f"model file '{path}' does not exist")
    return path


def _compile_error(path: pathlib.Path, exc: Exception) -> ParameterError:
    """MuJoCo's whole message on one line (it spans lines: 'XML parse error 8:' then the cause)."""
    return ParameterError(f"model file '{path}' does not compile: {' '.join(str(exc).split())}")


def load_model(path: str | pathlib.Path) -> mujoco.MjModel:
    path = _model_file(path)
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:   # MuJoCo's compile errors
        raise _compile_error(path, exc) from None


@dataclasses.dataclass(frozen=True)
class Sweep:
    """Eigenvalues over speed: per method, one row of (up to 4) slow roots per speed."""

    model_path: str
    timestep_s: float
    speeds_m_s: np.ndarray
    modes: dict[str, list[bs.LateralModes]]
    reference: whipple.WhippleMatrices       # Whipple model of the same MJCF
    reference_params: whipple.WhippleParams
    stable: dict[str, tuple[float, float] | None]   # (weave, capsize) per method and "reference"
    tyres: str = "contacts"                          # or "tyre force model"


def parse_speeds(text: str) -> np.ndarray:
    """'0:10:0.5' (start:stop:step, stop included) or '3,5,7' -> array of m/s."""
    try:
        if ":" in text:
            a, b, step = (float(x) for x in text.split(":"))
            if not step > 0 or b < a:
                raise ValueError
            speeds = np.arange(a, b + 0.5 * step, step)
        else:
            speeds = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise ParameterError(
            f"--speeds-m-s: expected 'start:stop:step' or 'v1,v2,...', got {text!r}") from None
    if speeds.size == 0 or not np.all(np.isfinite(speeds)) or np.any(speeds < 0) or np.any(speeds > 30):
        raise ParameterError(f"--speeds-m-s: speeds must be in [0, 30] m/s, got {text!r}")
    return speeds


def benchmark_scene() -> pathlib.Path:
    """The Meijaard et al. (2007) benchmark bicycle's scene (models/benchmark/scene.xml)."""
    return resources.model_xml("benchmark", "scene.xml")


def sweep(model_path: str | pathlib.Path | None = None, speeds_m_s: np.ndarray | None = None, *,
          joints: bs.BikeJoints | None = None, hold: dict[str, float] | None = None,
          methods: tuple[str, ...] = ("simulated", "stiff"), progress: bool = True,
          refine: bool = True, make_model: Callable[[], mujoco.MjModel] | None = None,
          make_ground: Callable[[mujoco.MjModel], bs.ForceGround] | None = None,
          free: tuple[str, ...] = ()) -> Sweep:
    """Linearize at every speed of the grid with each method; refine the stable range's ends.

    `make_model` (default: load `model_path`) builds a fresh model per method,
    since the linearizer edits its model; `joints` default: detected.
    `make_ground` gives the tyre force model of a bike without MuJoCo contacts;
    then only the "simulated" method applies.
    """
    speeds = np.arange(0.0, 10.01, 0.25) if speeds_m_s is None else np.asarray(speeds_m_s, float)
    make = make_model or (lambda: load_model(model_path or benchmark_scene()))
    if make_ground is not None:
        methods = tuple(m for m in methods if m == "simulated") or ("simulated",)
    lins = {}
    for name in methods:
        if name not in METHODS:
            raise ParameterError(f"method must be one of {sorted(METHODS)}, got {name!r}")
        m = make()
        opts = METHODS[name]
        ground = None
        if make_ground is not None:
            ground = make_ground(m)
            opts = dataclasses.replace(opts, settle_s=TYRE_SETTLE_S)
        lins[name] = bs.BicycleLinearizer(m, joints or bs.BikeJoints.detect(m), opts, hold=hold,
                                          ground=ground, free=free)
    first = next(iter(lins.values()))
    params = bs.whipple_params_from_model(first)
    ref = whipple.matrices(params)
    modes: dict[str, list[bs.LateralModes]] = {name: [] for name in lins}
    with progress_bar(total=len(speeds) * len(lins), desc="linearizing", unit="speed", enabled=progress) as bar:
        for name, lin in lins.items():
            for v in speeds:
                modes[name].append(lin.lateral_modes(float(v)))
                bar.update()
    stable: dict[str, tuple[float, float] | None] = {"reference": whipple.self_stable_range(
        ref, v_max_m_s=float(max(speeds.max(), 1e-3)))}
    for name, lin in lins.items():
        growth = np.array([mm.max_real_1_s for mm in modes[name]])
        if refine:
            stable[name] = bs.stable_range(lambda v, lin=lin: lin.lateral_modes(v).max_real_1_s, speeds)
        else:   # linear interpolation of the sign changes on the grid only
            stable[name] = _grid_range(speeds, growth)
    return Sweep(model_path=str(model_path), timestep_s=float(first.model.opt.timestep), speeds_m_s=speeds,
                 modes=modes, reference=ref, reference_params=params, stable=stable,
                 tyres="tyre force model" if make_ground is not None else "contacts")


def _grid_range(speeds: np.ndarray, growth: np.ndarray) -> tuple[float, float] | None:
    st = growth < 0
    if not st.any():
        return None
    i0 = int(np.argmax(st))
    lo = speeds[0] if i0 == 0 else np.interp(0.0, [growth[i0], growth[i0 - 1]], [speeds[i0], speeds[i0 - 1]])
    rest = np.nonzero(~st[i0:])[0]
    if rest.size == 0:
        return float(lo), math.inf
    i1 = i0 + int(rest[0])
    hi = np.interp(0.0, [growth[i1 - 1], growth[i1]], [speeds[i1 - 1], speeds[i1]])
    return float(lo), float(hi)


def is_benchmark(p: whipple.WhippleParams, rel: float = 1e-6) -> bool:
    """Whether the MJCF's Whipple parameters are Table 1's (so the published values apply)."""
    return all(math.isclose(getattr(p, f.name), getattr(whipple.BENCHMARK, f.name), rel_tol=rel, abs_tol=rel)
               for f in dataclasses.fields(p))


def named_roots(modes: bs.LateralModes) -> dict[str, complex]:
    return whipple.classify(modes.slow, modes.speed_m_s) if modes.slow.size == 4 else {}


def _c(z: complex) -> list[float]:
    return [round(z.real, 6), round(z.imag, 6)]


def summary(sw: Sweep, *, check_speeds_m_s: tuple[float, ...] = (3.0, 5.0)) -> dict:
    """JSON-able summary: stable ranges, their errors, eigenvalues at `check_speeds_m_s`."""
    out: dict = {"model": sw.model_path, "timestep_s": sw.timestep_s,
                 "speeds_m_s": [float(v) for v in sw.speeds_m_s]}
    ref_range = sw.stable["reference"]
    out["reference"] = {"weave_speed_m_s": ref_range[0] if ref_range else None,
                        "capsize_speed_m_s": ref_range[1] if ref_range else None,
                        "published_weave_speed_m_s": whipple.PUBLISHED_WEAVE_SPEED_M_S,
                        "published_capsize_speed_m_s": whipple.PUBLISHED_CAPSIZE_SPEED_M_S,
                        "is_benchmark": is_benchmark(sw.reference_params)}
    for name, rows in sw.modes.items():
        rng = sw.stable[name]
        entry: dict = {"weave_speed_m_s": rng[0] if rng else None,
                       "capsize_speed_m_s": rng[1] if rng else None}
        if rng and ref_range:   # relative errors against the Whipple model of this MJCF
            entry["weave_speed_error"] = rng[0] / ref_range[0] - 1.0 if ref_range[0] > 0 else None
            entry["capsize_speed_error"] = (rng[1] / ref_range[1] - 1.0
                                            if math.isfinite(rng[1]) and math.isfinite(ref_range[1]) else None)
        if rng and out["reference"]["is_benchmark"]:   # and against the paper's numbers
            entry["weave_speed_error_vs_published"] = rng[0] / whipple.PUBLISHED_WEAVE_SPEED_M_S - 1.0
            entry["capsize_speed_error_vs_published"] = rng[1] / whipple.PUBLISHED_CAPSIZE_SPEED_M_S - 1.0
        checks = {}
        for v in check_speeds_m_s:
            i = np.flatnonzero(np.isclose(sw.speeds_m_s, v))
            if i.size == 0:
                continue
            got = named_roots(rows[int(i[0])])
            want = whipple.classify(sw.reference.eigenvalues(v), v)
            checks[f"{v:g}"] = {k: {"mujoco": _c(got[k]), "reference": _c(want[k]),
                                    "error_re": got[k].real / want[k].real - 1.0,
                                    "error_im": (got[k].imag / want[k].imag - 1.0) if want[k].imag else 0.0}
                                for k in want if k in got}
        entry["eigenvalues"] = checks
        entry["roots"] = {f"{v:g}": [_c(complex(z)) for z in rows[int(i[0])].slow]
                          for v in check_speeds_m_s
                          for i in [np.flatnonzero(np.isclose(sw.speeds_m_s, v))] if i.size}
        entry["max_ignorable_coupling_1_s"] = max(mm.ignorable_coupling for mm in rows)
        entry["max_fast_root_1_s"] = max((float(np.max(np.abs(mm.fast))) for mm in rows if mm.fast.size),
                                         default=None)
        entry["min_fast_root_1_s"] = min((float(np.min(np.abs(mm.fast))) for mm in rows if mm.fast.size),
                                         default=None)
        out[name] = entry
    return out


def plot(sw: Sweep, path: str | pathlib.Path, *, title: str | None = None) -> pathlib.Path:
    """Real and imaginary parts against speed: reference lines, MuJoCo markers."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = pathlib.Path(path)
    vfine = np.linspace(float(sw.speeds_m_s.min()), float(sw.speeds_m_s.max()), 2000)
    ref = np.array([sw.reference.eigenvalues(v) for v in vfine])
    vv = np.repeat(vfine, 4)
    fig, (ax_re, ax_im) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    # dense dots rather than lines: the roots swap order where the branches cross
    dots = dict(color="k", ls="none", marker=".", ms=1.0, label="Whipple (analytic)")
    ax_re.plot(vv, ref.real.ravel(), **dots)
    ax_im.plot(vv, np.abs(ref.imag).ravel(), **dots)
    styles = {"simulated": dict(marker="o", mfc="none", color="tab:blue", ls="none", ms=5),
              "stiff": dict(marker="x", color="tab:red", ls="none", ms=4)}
    for name, rows in sw.modes.items():
        vs = np.concatenate([[mm.speed_m_s] * mm.slow.size for mm in rows])
        ev = np.concatenate([mm.slow for mm in rows])
        lab = {"simulated": f"MuJoCo with {sw.tyres}, as simulated (dt = {sw.timestep_s * 1e3:g} ms)",
               "stiff": "MuJoCo, no-slip contact limit (continuous time)"}[name]
        ax_re.plot(vs, ev.real, label=lab, **styles[name])
        ax_im.plot(vs, np.abs(ev.imag), label=lab, **styles[name])
    if is_benchmark(sw.reference_params):   # the paper's Table 2 itself
        v = whipple.PUBLISHED_SPEEDS_M_S
        pub = np.concatenate([whipple.PUBLISHED_CAPSIZE, whipple.PUBLISHED_CASTOR, whipple.PUBLISHED_WEAVE[1:],
                              whipple.PUBLISHED_V0[[2, 3]]])
        vp = np.concatenate([v, v, v[1:], [0.0, 0.0]])
        sq = dict(marker="s", mfc="none", color="k", ls="none", ms=8, label="Table 2 (Meijaard et al. 2007)")
        ax_re.plot(vp, pub.real, **sq)
        ax_im.plot(vp, np.abs(pub.imag), **sq)
    for ax in (ax_re, ax_im):   # stable ranges: the reference's dotted, MuJoCo's dashed
        for key, style in (("reference", dict(color="0.5", ls=":")), ("simulated", dict(color="tab:blue", ls="--"))):
            for v in sw.stable.get(key) or ():
                if math.isfinite(v):
                    ax.axvline(v, lw=1, **style)
        ax.grid(alpha=0.3)
    ax_re.axhline(0.0, color="0.3", lw=0.8)
    ax_re.set_ylim(-10, 10)   # as the paper's Fig. 3; the castor root leaves below
    ax_re.set_ylabel("Re(eigenvalue) [1/s]")
    ax_im.set_ylabel("|Im(eigenvalue)| [rad/s]")
    ax_im.set_xlabel("forward speed v [m/s]")
    ax_re.legend(loc="lower left", fontsize=8)
    name = pathlib.Path(sw.model_path).parent.name or sw.model_path
    ax_re.set_title(title or f"Lean/steer eigenvalues: {name}\n"
                    "self-stable between the lines (dotted: Whipple, dashed: MuJoCo)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    outputs.save_figure(fig, path, dpi=120)
    plt.close(fig)
    return path


def knife_edge_variant(model_path: str | pathlib.Path, joints: bs.BikeJoints = bs.BikeJoints(), *,
                       floor: str = "floor") -> mujoco.MjModel:
    """The model with its wheels made knife-edge MuJoCo contacts on its floor.

    For bicycles whose tyres are not MuJoCo contacts (the ride's trail bike uses a
    force model with contact disabled): each wheel body gets a flat contact
    ellipsoid (semi-axes r, 1 mm, r) with the benchmark's tyre settings, r =
    its hub height above the floor in the model's first keyframe (or qpos0),
    contacts are enabled, and only the floor (added at z = 0 if the model has
    none) and these tyres collide. This is the
    Whipple idealization of the bike's own geometry and mass: no tyre slip,
    compliance or crown radius.
    """
    path = _model_file(model_path)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        base = spec.compile()
    except ValueError as exc:   # MuJoCo's parse and compile errors
        raise _compile_error(path, exc) from None
    d = mujoco.MjData(base)
    if base.nkey:
        mujoco.mj_resetDataKeyframe(base, d, 0)
    mujoco.mj_forward(base, d)
    fid = mujoco.mj_name2id(base, mujoco.mjtObj.mjOBJ_GEOM, floor)
    floor_z = float(d.geom_xpos[fid][2]) if fid >= 0 else 0.0
    for g in spec.geoms:
        g.contype, g.conaffinity = 0, 0
    if fid < 0:   # a bare bike file: flat ground at z = 0
        spec.worldbody.add_geom(name=floor, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05])
    fl = spec.geom(floor)
    fl.contype, fl.conaffinity, fl.condim = 1, 1, 3
    dt = float(base.opt.timestep)
    for role in ("rear_wheel", "front_wheel"):
        jid = mujoco.mj_name2id(base, mujoco.mjtObj.mjOBJ_JOINT, getattr(joints, role))
        if jid < 0:
            raise ParameterError(f"model has no joint '{getattr(joints, role)}' (the {role} joint)")
        bid = int(base.jnt_bodyid[jid])
        radius = float(d.xpos[bid][2] - floor_z)
        if not radius > 0.05:
            raise ParameterError(f"{role}: hub height above the floor must be > 0.05 m, got {radius:.4f}")
        body = spec.body(mujoco.mj_id2name(base, mujoco.mjtObj.mjOBJ_BODY, bid))
        # the wheel's axle is its hinge axis (local): lay the ellipsoid's thin axis along it
        axis = base.jnt_axis[jid]
        if abs(abs(axis[1]) - 1.0) > 1e-9:
            raise ParameterError(f"{role}: wheel hinge axis must be the body's y axis, got {axis}")
        body.add_geom(name=f"{role}_knife_edge", type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
                      size=[radius, 0.001, radius], contype=1, conaffinity=1, condim=3,
                      friction=[3.0, 0.0, 0.0], solref=[2.0 * dt, 1.0],
                      solimp=[0.99, 0.999, 0.0001, 0.5, 2.0], priority=1, density=0.0, group=3,
                      mass=0.0)
    spec.option.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    return spec.compile()


def without_joint_damping(model: mujoco.MjModel, joints: bs.BikeJoints) -> mujoco.MjModel:
    """Zero the damping of the steer and wheel joints: the lossless Whipple idealization."""
    for role in ("steer", "rear_wheel", "front_wheel"):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, getattr(joints, role))
        if jid >= 0:
            model.dof_damping[model.jnt_dofadr[jid]] = 0.0
    return model
