"""Plausibility of the measurements: gap sensors out of range, stuck or dropped out.

A rigid body's gaps satisfy r = gap1 - gap2 + gap3 - gap4 = 0 [m], so ``GapSensorMonitor``
reconstructs a reading out of range, jumped or stuck (``reconstruct``) and re-admits it once it
agrees. ``fault``: 0 all four used, k = 1..4 sensor k reconstructed, 5 several invalid or an
inconsistency not isolated. The rules and their dead bands: ``docs/decisions.md``. C twin:
``native/controller/sensors.c``.
"""
from __future__ import annotations

from dataclasses import dataclass

from .metadata import Param, ParameterTable, Range

#: Range of the gap sensors [m] (paper, section 3.1: 4 mm .. 10 mm).
SENSOR_MIN, SENSOR_MAX = 4e-3, 10e-3
#: Tolerance of the range's ends [m]: a reading is invalid once it is more than this beyond an
#: end (and valid again once it is inside the range; why 50 um: docs/results/controller-notes.md).
RANGE_TOL = 0.05e-3
#: Parity residual above which the four gaps disagree [m]: 10 times the
#: residual's rms under 10 um rms white noise on every sensor (20 um).
PARITY_TOL = 0.2e-3
#: A change of one reading in one sample that no rigid motion of one pole alone gives [m].
JUMP_TOL = 0.2e-3
#: A reading that changed by no more than this did not change [m].
FROZEN_EPS = 1e-12
#: Another reading changed when it moved by more than this [m].
MOVE_EPS = 1e-9
#: Times [s] for the stuck rule, re-admission and an unisolated inconsistency.
FROZEN_TIME, RECOVER_TIME, PERSIST_TIME = 0.01, 0.1, 0.05


#: The thresholds a control engineer tunes to the sensors' noise, as the controller FMUs'
#: parameters (their ranges are the ones ``SensorSettings`` checks;
#: ``maglev.config.TUNING_PARAMETERS``).
SENSOR_TUNING = ParameterTable([
    Param("sensor_parity_tol", PARITY_TOL, "m", "gap sensor monitor: parity residual gap1 - gap2 + "
          "gap3 - gap4 above which the four gaps disagree (re-admission below half of it); about "
          "10 times the residual's rms under the sensors' noise (0.2 mm for 10 um rms each)",
          Range(0.0, 2e-3)),
    Param("sensor_jump_tol", JUMP_TOL, "m", "gap sensor monitor: a change of one reading in one "
          "sample that no rigid motion of one pole gives (the other readings within half of it)",
          Range(0.0, 2e-3)),
    Param("sensor_range_tol", RANGE_TOL, "m", "gap sensor monitor: a reading this far beyond the "
          "sensors' range is invalid (valid again inside the range)", Range(0.0, 2e-3, lo_inclusive=True)),
    Param("sensor_frozen_eps", FROZEN_EPS, "m", "gap sensor monitor: a reading that changed by no "
          "more than this in a sample did not change (below sensor_move_eps's range)",
          Range(0.0, 1e-10, lo_inclusive=True)),
    Param("sensor_move_eps", MOVE_EPS, "m", "gap sensor monitor: another reading moved when it "
          "changed by more than this (above sensor_frozen_eps's range)", Range(1e-10, 1e-5)),
    Param("sensor_frozen_time", FROZEN_TIME, "s", "gap sensor monitor: how long a reading must "
          "stay still while another moves to be taken as stuck", Range(0.0, 10.0)),
    Param("sensor_recover_time", RECOVER_TIME, "s", "gap sensor monitor: how long an excluded "
          "sensor must agree again before it is re-admitted", Range(0.0, 10.0)),
    Param("sensor_persist_time", PERSIST_TIME, "s", "gap sensor monitor: how long the four gaps may "
          "disagree with no sensor isolated before it is reported", Range(0.0, 10.0)),
])


@dataclass(frozen=True)
class SensorSettings:
    """The thresholds of ``GapSensorMonitor`` (defaults: the constants; ``docs/decisions.md``).

    Parameters
    ----------
    range_tol : float
        Tolerance band of the range's ends [m] (invalid beyond it, valid again inside the range).
    parity_tol, jump_tol : float
        Parity residual above which the gaps disagree (re-admission below half of it), and a
        one-sample change no rigid motion of one pole gives (the others within half of it) [m].
    frozen_eps, move_eps : float
        A reading that changed by no more than frozen_eps did not change; by more than move_eps,
        it moved [m].
    frozen_time, recover_time, persist_time : float
        Times of the stuck rule, of re-admission and of an unisolated inconsistency [s].
    """

    range_tol: float = RANGE_TOL
    parity_tol: float = PARITY_TOL
    jump_tol: float = JUMP_TOL
    frozen_eps: float = FROZEN_EPS
    move_eps: float = MOVE_EPS
    frozen_time: float = FROZEN_TIME
    recover_time: float = RECOVER_TIME
    persist_time: float = PERSIST_TIME

    def __post_init__(self):
        for name in ("range_tol", "parity_tol", "jump_tol", "frozen_eps", "move_eps",
                     "frozen_time", "recover_time", "persist_time"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v < float("inf")):
                raise ValueError(f"sensor setting {name} = {v!r} is out of range: a finite "
                                 f"value >= 0")
        for name in ("parity_tol", "jump_tol"):
            tuned = SENSOR_TUNING[f"sensor_{name}"]
            if not tuned.ok(getattr(self, name)):
                raise ValueError(f"sensor setting {name} = {getattr(self, name)!r} is out of range: "
                                 f"allowed {tuned.allowed()}")
        if not self.frozen_eps < self.move_eps:
            raise ValueError(f"sensor settings frozen_eps = {self.frozen_eps!r}, move_eps = "
                             f"{self.move_eps!r}: frozen_eps must be below move_eps")


NONE, SEVERAL = 0, 5
#: Signs of the parity relation r = sum s_k gap_k.
PARITY = (1.0, -1.0, 1.0, -1.0)
_OTHERS = ((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2))


def _mm(x: float) -> str:
    return f"{x * 1e3:.4g} mm"


def reconstruct(gaps, k: int) -> float:
    """Gap of pole k+1 (k = 0..3) from the other three by r = 0 [m]."""
    r = gaps[0] - gaps[1] + gaps[2] - gaps[3]
    return gaps[k] - PARITY[k] * r


class GapSensorMonitor:
    """Checks the four gap readings (and the currents) every sample (module docstring).

    Parameters
    ----------
    Ts : float
        Sample period [s], for the times of the rules.
    lo, hi : float
        Range of the gap sensors [m].
    i_min, i_max : float or None
        Rating of the coil currents [A] (None: not checked).
    parity_tol, jump_tol, settings : optional
        Thresholds [m] (default: the settings'), and the settings (default: the module's constants).
    """

    def __init__(self, Ts: float = 1e-3, lo: float = SENSOR_MIN, hi: float = SENSOR_MAX,
                 i_min: float | None = None, i_max: float | None = None,
                 parity_tol: float | None = None, jump_tol: float | None = None,
                 settings: SensorSettings | None = None):
        if not (0.0 <= lo < hi):
            raise ValueError(f"gap sensor range {lo!r} .. {hi!r} m is not 0 <= lo < hi")
        self.settings = st = SensorSettings() if settings is None else settings
        self.lo, self.hi = lo, hi
        self.i_min, self.i_max = i_min, i_max
        self.parity_tol = st.parity_tol if parity_tol is None else parity_tol
        self.jump_tol = st.jump_tol if jump_tol is None else jump_tol
        self.set_period(Ts)
        self.events: list[str] = []
        #: False: pass the readings through unchecked (for comparisons).
        self.enabled = True
        self.reset()

    def set_period(self, Ts: float) -> None:
        """Count the rules' times in samples of Ts [s] from now on (the history is kept)."""
        self.Ts = Ts
        st = self.settings
        self.n_frozen = max(3, round(st.frozen_time / Ts))
        self.n_recover = max(3, round(st.recover_time / Ts))
        self.n_persist = max(3, round(st.persist_time / Ts))

    def reset(self) -> None:
        """Forget the history: all sensors valid, no fault."""
        self.prev = None               # readings of the previous sample
        self.frozen = [0, 0, 0, 0]     # samples a reading stood still while others moved
        self.excluded = 0              # 1..4: sensor excluded, 0: none
        self.reason = ""
        self.moved = False             # the excluded reading moved since exclusion
        self.agree = 0                 # samples the excluded reading agreed
        self.persist = 0               # samples of an unisolated inconsistency
        self.fault = NONE
        self.residual = 0.0
        self.out_gap = [False] * 4     # reading outside the sensor range
        self.out_i = [False] * 4       # current beyond the rating

    def get_state(self):
        return [None if self.prev is None else list(self.prev), list(self.frozen), self.excluded,
                self.reason, self.moved, self.agree, self.persist, self.fault, self.residual,
                list(self.out_gap), list(self.out_i)]

    def set_state(self, state) -> None:
        if state is None:
            self.reset()
            return
        (prev, frozen, self.excluded, self.reason, self.moved, self.agree, self.persist,
         self.fault, self.residual, out_gap, out_i) = state
        self.prev = None if prev is None else list(prev)
        self.frozen, self.out_gap, self.out_i = list(frozen), list(out_gap), list(out_i)

    def drain_events(self) -> list[str]:
        """The messages since the last call, oldest first."""
        ev, self.events = self.events, []
        return ev

    def check(self, gaps, currents=None):
        """The gaps the controller should use this sample (a tuple of 4) [m]."""
        if not self.enabled:
            return gaps
        g = tuple(gaps)
        g0, g1, g2, g3 = g
        lo, hi, st = self.lo, self.hi, self.settings
        tol, frozen_eps, move_eps = st.range_tol, st.frozen_eps, st.move_eps
        r = g0 - g1 + g2 - g3
        self.residual = r
        # range of each reading, with the tolerance band at the ends (events on a change only):
        # a valid reading becomes invalid beyond the band, an invalid one valid inside the range
        w0, w1, w2, w3 = was = self.out_gap
        lo_t, hi_t = lo - tol, hi + tol
        out = [not (lo <= g0 <= hi) if w0 else not (lo_t <= g0 <= hi_t),
               not (lo <= g1 <= hi) if w1 else not (lo_t <= g1 <= hi_t),
               not (lo <= g2 <= hi) if w2 else not (lo_t <= g2 <= hi_t),
               not (lo <= g3 <= hi) if w3 else not (lo_t <= g3 <= hi_t)]
        if out != was:
            for k in range(4):
                if out[k] != was[k]:
                    self.events.append(
                        f"gap{k + 1} = {_mm(g[k])} is outside the gap sensor range "
                        f"{_mm(lo)} .. {_mm(hi)}: invalid (saturated)" if out[k] else
                        f"gap{k + 1} = {_mm(g[k])} is back inside the gap sensor range")
            self.out_gap = out
        if currents is not None and self.i_max is not None:
            self._check_currents(currents)
        # stuck rule: count samples a reading stood still while another moved
        prev = self.prev
        jump = -1
        if prev is not None:
            p0, p1, p2, p3 = prev
            d = (abs(g0 - p0), abs(g1 - p1), abs(g2 - p2), abs(g3 - p3))
            dmax = max(d)
            frozen = self.frozen
            if dmax > move_eps:
                # a reading within frozen_eps (< move_eps) is not the one that moved: another
                # moved by dmax
                for k in range(4):
                    frozen[k] = 0 if d[k] > frozen_eps else frozen[k] + 1
            else:
                for k in range(4):
                    if d[k] > frozen_eps:
                        frozen[k] = 0
            if dmax > self.jump_tol:
                big = [k for k in range(4) if d[k] > self.jump_tol]
                if len(big) == 1 and all(d[j] <= 0.5 * self.jump_tol for j in _OTHERS[big[0]]):
                    jump = big[0]
            if self.excluded and d[self.excluded - 1] > frozen_eps:
                self.moved = True
        self.prev = g
        n_out = out.count(True)
        if self.excluded:
            self._while_excluded(g, r, out, n_out)
        else:
            self._find_fault(g, r, out, n_out, jump)
        # the gaps to use
        fault = self.fault
        if fault == NONE or fault == SEVERAL:
            return g
        k = fault - 1
        g = list(g)
        g[k] = g[k] - PARITY[k] * r
        return tuple(g)

    def _set_fault(self, fault: int, message: str) -> None:
        if fault != self.fault:
            self.fault = fault
            self.events.append(f"sensor_fault = {fault}: {message}")

    def _exclude(self, k: int, reason: str) -> None:
        self.excluded = k + 1
        self.reason = reason
        self.moved = False
        self.agree = 0
        self.persist = 0
        others = ", ".join(f"gap{j + 1}" for j in _OTHERS[k])
        self._set_fault(k + 1, f"gap sensor {k + 1} (gap{k + 1}) {reason}: excluded, gap{k + 1} "
                               f"reconstructed from {others} (rigid body: "
                               f"gap1 - gap2 + gap3 - gap4 = 0)")

    def _find_fault(self, g, r, out, n_out, jump) -> None:
        if n_out == 1:
            k = out.index(True)
            self._exclude(k, f"reads {_mm(g[k])}, outside its range {_mm(self.lo)} .. {_mm(self.hi)}")
            return
        if n_out > 1:
            self.persist = 0
            names = ", ".join(f"gap{k + 1}" for k in range(4) if out[k])
            self._set_fault(SEVERAL, f"{names} outside the gap sensor range: no reconstruction "
                                     f"possible, readings used as they are")
            return
        if abs(r) <= self.parity_tol:
            self.persist = 0
            if self.fault != NONE:
                self._set_fault(NONE, "all four gap sensors consistent again, all used")
            return
        # the four readings disagree: which one?
        if jump >= 0:
            self._exclude(jump, f"jumped to {_mm(g[jump])} (gap1 - gap2 + gap3 - gap4 = "
                                f"{_mm(r)})")
            return
        stuck = [k for k in range(4) if self.frozen[k] >= self.n_frozen]
        if len(stuck) == 1:
            k = stuck[0]
            self._exclude(k, f"is stuck at {_mm(g[k])} (gap1 - gap2 + gap3 - gap4 = {_mm(r)})")
            return
        self.persist += 1
        if self.persist >= self.n_persist:
            self._set_fault(SEVERAL, f"gap1 - gap2 + gap3 - gap4 = {_mm(r)}: the gap sensors "
                                     f"disagree and the faulty one cannot be isolated; all four "
                                     f"used")

    def _while_excluded(self, g, r, out, n_out) -> None:
        k = self.excluded - 1
        if any(out[j] for j in _OTHERS[k]):
            # a second invalid reading: three sensors cannot be checked, nor two reconstruct
            names = ", ".join(f"gap{j + 1}" for j in range(4) if out[j] or j == k)
            self._set_fault(SEVERAL, f"{names} invalid: no reconstruction possible, readings "
                                     f"used as they are")
            return
        if self.fault == SEVERAL:
            self._exclude(k, self.reason)
        # re-admission
        if not out[k] and self.moved and abs(r) <= 0.5 * self.parity_tol:
            self.agree += 1
        else:
            self.agree = 0
        if self.agree >= self.n_recover:
            self.excluded = 0
            self.frozen[k] = 0
            self._set_fault(NONE, f"gap sensor {k + 1} (gap{k + 1}) agrees with the other three "
                                  f"again: re-admitted, all four used")

    def _check_currents(self, currents) -> None:
        lo, hi = self.i_min, self.i_max
        if lo is not None:
            c0, c1, c2, c3 = currents
            if (lo <= c0 <= hi and lo <= c1 <= hi and lo <= c2 <= hi and lo <= c3 <= hi
                    and not any(self.out_i)):
                return      # all four within the rating, as they were
        for k in range(4):
            i = currents[k]
            beyond = i > hi or (lo is not None and i < lo)
            if beyond != self.out_i[k]:
                self.out_i[k] = beyond
                self.events.append(
                    f"i{k + 1} = {i:.4g} A is beyond the coil rating {lo:.4g} A .. {hi:.4g} A"
                    if beyond else f"i{k + 1} = {i:.4g} A is back within the coil rating")
