"""Users' dampers that misbehave, for the fault suite (plugged in as `hostile:<Class>`).

`Hostile` is a linear damper (damping_n_s_m) that, from simulated time `at_s` on, does what its
`fault` names (see FAULTS): raises in one of its members, returns NaN, infinity, a string, None or
an array instead of a number, a negative rate sensitivity, or a state() of another length.
The other classes break the protocol from the start.
"""

from __future__ import annotations

import math

import numpy as np

#: fault name -> the member that misbehaves
FAULTS = {
    "advance raises": "advance", "advance recursion": "advance", "advance memory": "advance",
    "advance exits": "advance",
    "force raises": "force_n", "force NaN": "force_n", "force inf": "force_n", "force string": "force_n",
    "force None": "force_n", "force array": "force_n", "force huge": "force_n", "force numeric string": "force_n",
    "force bool": "force_n",
    "sensitivity NaN": "rate_sensitivity_n_s_m", "sensitivity negative": "rate_sensitivity_n_s_m",
    "sensitivity inf": "rate_sensitivity_n_s_m",
    "state grows": "state", "state shrinks": "state", "state strings": "state", "state raises": "state",
    "state 2-D": "state", "sense raises": "sense", "reset raises": "reset", "init raises": "__init__",
    "none": "",
}


class Hostile:
    state_names = ("force_n", "rate_m_s")

    def __init__(self, fault: str = "none", at_s: float = 0.3, damping_n_s_m: float = 1500.0):
        if fault not in FAULTS:
            raise ValueError(f"fault must be one of {sorted(FAULTS)}, got {fault!r}")
        if fault == "init raises":
            raise OSError(2, "No such file or directory", "valve-map.csv")
        self.fault, self.at_s, self.c = fault, float(at_s), float(damping_n_s_m)
        self._t = 0.0
        self._v = 0.0

    def _now(self, fault: str) -> bool:
        return self.fault == fault and self._t >= self.at_s - 1e-9

    def reset(self, travel_m):
        if self.fault == "reset raises":
            raise ValueError("the valve map is missing")
        self._v = 0.0

    def sense(self, sensors):
        if self._now("sense raises"):
            raise RuntimeError(f"accelerometer read {sensors.axle_accel_m_s2:.1f} m/s^2 out of range")

    def advance(self, dt_s, travel_m, rate_m_s):
        self._t += dt_s
        self._v = rate_m_s
        if self._now("advance raises"):
            raise ZeroDivisionError("float division by zero")
        if self._now("advance recursion"):
            self._t -= dt_s
            self.advance(dt_s, travel_m, rate_m_s)
        if self._now("advance memory"):
            raise MemoryError("valve table of 10**12 entries")
        if self._now("advance exits"):
            raise SystemExit(3)          # a plugin calling sys.exit(3)

    def force_n(self):
        f = self.c * self._v
        for fault, value in (("force NaN", math.nan), ("force inf", math.inf), ("force string", "fast"),
                             ("force None", None), ("force array", np.array([f, f])), ("force huge", 1e12),
                             ("force numeric string", "12"), ("force bool", True)):
            if self._now(fault):
                return value
        if self._now("force raises"):
            raise KeyError("rebound")
        return f

    def rate_sensitivity_n_s_m(self):
        for fault, value in (("sensitivity NaN", math.nan), ("sensitivity negative", -800.0),
                             ("sensitivity inf", math.inf)):
            if self._now(fault):
                return value
        return self.c

    def state(self):
        f = self.c * self._v
        if self._now("state grows"):
            return np.array([f, self._v, 0.0])
        if self._now("state shrinks"):
            return np.array([f])
        if self._now("state strings"):
            return ["high", "low"]
        if self._now("state 2-D"):
            return np.array([[f], [self._v]])
        if self._now("state raises"):
            raise IndexError("list index out of range")
        return np.array([f, self._v])


class NumpyNumbers(Hostile):
    """Returns numpy float32 and integer numbers: numbers all the same (it must ride)."""

    def force_n(self):
        return np.float32(self.c * self._v)

    def rate_sensitivity_n_s_m(self):
        return np.int64(round(self.c))


class NoForce:
    """Lacks force_n."""

    state_names = ()

    def reset(self, travel_m):
        pass

    def advance(self, dt_s, travel_m, rate_m_s):
        pass

    def rate_sensitivity_n_s_m(self):
        return 0.0

    def state(self):
        return np.zeros(0)


class ListNames(Hostile):
    """state_names a list of two numbers."""

    state_names = [1, 2]


class NegativeAtRest(Hostile):
    """A negative rate sensitivity from the start (the probe at rest sees it)."""

    def rate_sensitivity_n_s_m(self):
        return -1.0


class WithArray(Hostile):
    """Holds a numpy array and a nested table among its parameters, and the default repr (with
    its address): its logs must still be byte-identical between runs."""

    def __init__(self, table=((0.0, 0.0), (1.0, 1500.0)), **kwargs):
        super().__init__(**kwargs)
        self.table = np.asarray(table, dtype=float)


class Named(Hostile):
    """`state_names` from its params (two names), for the names a log cannot take as they are."""

    def __init__(self, names: tuple[str, ...] = ("force_n", "rate_m_s"), **params):
        super().__init__(**params)
        self.state_names = tuple(names)
