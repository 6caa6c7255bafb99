"""The supervisor: which design the law runs with, chosen from what the estimators report.

A design (``maglev.law.Design``) is made for a key: the schedule's cell, the sample period, the
delay assumed, the coil (L, R) and the mode's kind. ``Supervisor.sample`` runs the stages
numbered beside its calls (1 wait for a measurement, 2 sensor check, 3 start, 4 timing,
5 retime, 6 coil, 7 the law, 8 reschedule; ``docs/controller.md`` draws them). Every change of
design goes through ``maglev.law.switch``; the supervisor writes none of the law's state.
C twin: ``native/controller/supervisor.c``, stage for stage.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import coil as coil_id
from . import delay, geometry, law, schedule, timing
from .config import ControllerConfig, lpf_coefficient
from .design import DofDesign, design_dof, dof_model, one_blas_thread
from .interpolation import equal_at_nodes, flatten_dof, held_kept, interpolate_dofs
from .law import Design, LawState
from .modes import GAP_LENGTH, MODES, ZERO_POWER
from .parameters import GAP_TRACK
from .sensors import NONE, GapSensorMonitor


def design_law(mode: int) -> int:
    """The design a mode uses: ZERO_POWER, or GAP_LENGTH (also for semi-zero-power)."""
    return ZERO_POWER if mode == ZERO_POWER else GAP_LENGTH


@lru_cache(maxsize=4096)
def cell_designs(config: ControllerConfig, cell: tuple[int, int], kind: int,
                 Ts: float | None = None,
                 delay: int | None = None) -> tuple[DofDesign, DofDesign, DofDesign]:
    """The three degrees of freedom's designs at a cell's centre, memoised.

    ``kind`` is ``design_law(mode)``; ``Ts`` [s] and ``delay`` (0/1) default to the configuration's.
    The tilts share one design when their models are equal (J_alpha = J_beta).
    """
    Ts = config.Ts if Ts is None else Ts
    delay = config.initial_delay if delay is None else delay
    g_op, i_op = config.cell_centre(cell)
    integral = config.integral or kind == ZERO_POWER
    made: dict = {}
    designs = []
    with one_blas_thread():
        for dof in range(3):
            model = dof_model(config.params, dof, g_op, i_op)
            if model not in made:
                made[model] = design_dof(model, Ts, config.tau, kind, delay,
                                         config.disturbance_observer, integral,
                                         config.observer_speeds)
            designs.append(made[model])
    return tuple(designs)


@lru_cache(maxsize=1024)
def node_stacks(config: ControllerConfig, cell: tuple[int, int], kind: int, nodes: tuple,
                delay: int) -> tuple:
    """The designs an interpolation between ``nodes`` [s] needs, memoised: (the first node's
    ``cell_designs``, whether the tilts share theirs, the per-node ``flatten_dof`` arrays,
    ``equal_at_nodes``, ``held_kept``).
    """
    made = [cell_designs(config, cell, kind, t, delay) for t in nodes]
    shared = made[0][2] is made[0][1]
    n = 2 if shared else 3
    stacks = [np.array([x for D in m[:n] for x in flatten_dof(D)]) for m in made]
    same = equal_at_nodes(stacks)
    return made[0], shared, stacks, same, held_kept(made[0][:n], same)


@lru_cache(maxsize=4096)
def law_design(model: ControllerConfig, cell: tuple[int, int], kind: int, period: float,
               delay: int) -> Design:
    """The law's design for a key: ``model`` the configuration with the coil adopted, the
    schedule's ``cell``, the mode's ``kind`` (``design_law``), ``period`` [s], ``delay`` (0/1)."""
    g_op, i_op = model.cell_centre(cell)
    p = model.params
    a = p.L / model.current_limit_tau
    nodes = timing.design_nodes(period, model.Ts, *model.served_steps)
    if nodes is None:
        dofs = cell_designs(model, cell, kind, period, delay)
    else:
        # between nodes of the design grid: interpolated (maglev.timing, "Varying steps")
        like, shared, stacks, same, held = node_stacks(model, cell, kind, nodes[0], delay)
        dofs = interpolate_dofs(stacks, nodes[1], like[:2] if shared else like, same, held)
        if shared:     # the tilts share one design when their models are equal (cell_designs)
            dofs = (*dofs, dofs[1])
    return Design(dofs=dofs,
                  g_op=(g_op, 0.0, 0.0), i_op=(i_op, 0.0, 0.0), e_op=(p.R * i_op, 0.0, 0.0),
                  period=period, delay=delay, lpf=lpf_coefficient(model.fc, period),
                  limit=(p.R - a, a * model.i_min, a * model.i_max), e_max=model.e_max,
                  z_min=model.z_min, z_max=model.z_max,
                  disturbance_observer=model.disturbance_observer)


def awaiting_measurement(gaps, currents) -> bool:
    """Whether the inputs are what unconnected inputs read: every gap at or below 0, no current."""
    return max(gaps) <= GAP_TRACK and not any(currents)


@dataclass(slots=True)
class ControllerState:
    """What one sample leaves for the next (immutable values: ``copy`` is exact).

    Attributes
    ----------
    started : bool
        The observers have started at a measurement.
    cell, sched : tuple of 2
        The schedule's cell (int, int) and low-passed scheduling gap [m] and current [A].
    period, delay : float, int
        Sample period [s] and delay (0 or 1) of the present design.
    h_last : float
        The communication step of the last sample [s].
    coil : tuple of 2 float
        The coils' (L, R) of the designs, as factors of the nominal [-].
    late : bool
        The host samples late (reverse Gauss-Seidel, ``maglev.timing``).
    outputs : tuple
        Coil voltages [V] of the last sample and the one before, newest first.
    law : LawState
        The law's state.
    """

    started: bool
    cell: tuple
    sched: tuple
    period: float
    delay: int
    h_last: float
    coil: tuple
    late: bool
    outputs: tuple
    law: LawState

    def copy(self) -> "ControllerState":
        """An exact, independent copy (the values are immutable)."""
        return ControllerState(self.started, self.cell, self.sched, self.period, self.delay,
                               self.h_last, self.coil, self.late, self.outputs, self.law.copy())


class Supervisor:
    """The law, the estimators (``sensors``, ``timing``, ``coil``), and the choice of design.

    Attributes: ``state`` (``ControllerState``); ``events``, the timing check's and the coil
    adoption's messages since the last drain; ``g_op`` [m], ``i_op`` [A], the present cell's
    operating point.
    """

    def __init__(self, config: ControllerConfig):
        self.config = c = config
        p = c.params
        self._served = c.served_steps
        self._rates = {}
        self.sensors = GapSensorMonitor(c.Ts, c.gap_sensor_min, c.gap_sensor_max,
                                        i_min=c.i_min, i_max=c.i_max, settings=c.sensors)
        self.timing = delay.DelayEstimator(p, c.timing)
        self.coil = coil_id.CoilEstimator(p, c.coil)
        self.events: list[str] = []
        self._models = {}
        self._keyed = None
        self.reset()
        # the starting cell's design, so that a configuration it fails for is refused here (the
        # C's mgl_controller_init does the same); the first sample uses it
        self.design(GAP_LENGTH)

    def reset(self, gap: float | None = None, current: float = 0.0) -> None:
        """Start afresh, at rest at ``gap`` (default z0) with ``current``, waiting for a measurement."""
        c = self.config
        gap = c.params.z0 if gap is None else gap
        cell = c.schedule_cell(gap, current)
        g_op, i_op = c.cell_centre(cell)
        self.state = ControllerState(
            started=False, cell=cell, sched=(gap, current), period=c.Ts, delay=c.initial_delay,
            h_last=c.Ts, coil=(1.0, 1.0), late=False, outputs=(),
            law=law.rest(g_op, i_op, gap, current, c.params.R * current, c.observer_states))
        self.timing.reset()
        self.coil.reset()
        self._set_model()

    def _set_model(self) -> None:
        """The configuration of the coil adopted (``state.coil``): the designs are made for it."""
        self._model = self._model_of(self.state.coil)
        self._set_key()

    def _model_of(self, coil: tuple[float, float]) -> ControllerConfig:
        """``config.design_config.with_coil(coil)``, memoised (the estimators' settings are no
        part of a design); ValueError for a coil beyond the parameters' ranges."""
        m = self._models.get(coil)
        if m is None:
            m = self._models[coil] = self.config.design_config.with_coil(coil)
        return m

    def _set_key(self) -> None:
        """The present cell's operating point, the period's coefficients; designs on first use."""
        st = self.state
        keyed = self._keyed
        if keyed is None or keyed[0] != st.cell or keyed[1] is not self._model:
            # the cell's and the coil's part (a changing-step host changes only the period)
            c = self.config
            self._keyed = (st.cell, self._model)
            self.g_op, self.i_op = c.cell_centre(st.cell)
            self._cell_test = c.cell_test(st.cell)     # the schedule's, made once per cell
            self.e_op = (self._model.params.R * self.i_op, 0.0, 0.0)
        self._designs = {}
        period = st.period
        a = self._rates.get(period)
        if a is None:
            a = self._rates[period] = self.config.schedule_coefficient(period)
        self._sched = a
        if self.sensors.Ts != period:     # sample() may have set it already
            self.sensors.set_period(period)

    def design(self, mode: int) -> Design:
        """The law's design for ``mode`` in the present cell, period, delay and coil."""
        d = self._designs.get(mode)
        if d is None:
            st = self.state
            d = self._designs[mode] = law_design(self._model, st.cell, design_law(mode),
                                                 st.period, st.delay)
        return d

    def designs(self, mode: int) -> tuple:
        """The three degrees of freedom's designs (``DofDesign``) for ``mode`` at present."""
        return self.design(mode).dofs

    def _switch(self, change) -> None:
        """Change the key (``change()`` does) and carry the law over (``maglev.law.switch``)."""
        mode = self.state.law.mode
        old = self.design(mode) if mode is not None else None
        change()
        if old is not None:
            law.switch(old, self.design(mode), self.state.law, mode)

    def sample(self, gaps, currents, z_ref: float, mode: int, period: float | None = None,
               h: float | None = None):
        """One controller sample: measurements in, four coil voltages [V] out.

        ``gaps``, ``currents``: of poles 1..4 [m], [A]; ``z_ref``: gap command [m]; ``mode``: 0, 1,
        2 (ValueError otherwise); ``period``: the sample period to design for, ``h``: the time to
        the next sample [s] (defaults: the present period).
        """
        if mode not in MODES:
            raise ValueError(f"input mode = {mode!r} is out of range: allowed 0, 1, 2")
        st = self.state
        if not st.started and awaiting_measurement(gaps, currents):           # stage 1
            # Unconnected inputs (fmpy.ssp starts every connector at 0): starting the observers
            # there and seeing the magnet 5 mm away a sample later would read as a fall at
            # 5 m/s; the controller waits, with zero voltage, for a measurement.
            return st.law.out
        period = st.period if period is None else period
        if period != self.sensors.Ts:
            self.sensors.set_period(period)
        gaps = self.sensors.check(gaps, currents)                              # stage 2
        currents = tuple(currents)
        gv = geometry.to_virtual(gaps)
        iv = geometry.to_virtual(currents)
        if not st.started:
            self._start(gv, iv)                                                # stage 3
            st = self.state
        h = period if h is None else h
        delay = self._check_timing(gaps, currents, h)                          # stage 4
        # what the timing estimator reports of the pairing: the delay its data favour
        favour = self.timing.favour
        # the time since the last sample: the last step, or this one when the host samples late
        interval = h if st.late else st.h_last
        last = st.period
        self._retime(period, delay)                                            # stage 5
        if st.late and st.period != last:
            # sampled late: the prediction for this sample was made over the last step, but the
            # coils saw this one
            self._repredict(st.delay)
        if self.config.adapt_coil:                                             # stage 6
            self._identify_coil(gaps, currents, interval, favour == st.delay)
        design, last_mode = self.design(mode), st.law.mode
        if last_mode is not None and last_mode != mode:
            # a change of mode is a change of design
            law.switch(self.design(last_mode), design, st.law, mode)
        coil = law.sample(design, st.law, gv, iv, currents, z_ref, mode)           # stage 7
        self._reschedule(gv[0], iv[0], mode)                                   # stage 8
        st.h_last = h
        st.outputs = (coil, st.outputs[0]) if st.outputs else (coil,)
        self.timing.output(coil)
        return coil

    def _start(self, gv, iv) -> None:
        """First measurement: start the observers, the schedule and the command at it."""
        self.reset(gv[0], iv[0])
        law.start(self.state.law, gv, iv)
        self.state.started = True

    def _check_timing(self, gaps, currents, h) -> int:
        """Stage 4: what the timing estimator says of the delay and of the sampling; the delay
        to design for (0/1). ``state.late`` follows the sampling found."""
        st = self.state
        est = self.timing
        contradicted = est.observe(gaps, currents, st.h_last, st.delay, h, st.late)
        if est.late_found:
            st.late = not st.late
            est.resampled()
            self.coil.reset()       # its data were regressed over the other interval
            return st.delay
        if not contradicted:
            return st.delay
        other = 1 - st.delay
        if self.config.delay_steps == timing.AUTO:
            est.switched()
            self._repredict(other)
            self.coil.restart()     # its regression paired the currents with the other voltage
            return other
        n = est.settings.persistence
        if est.count == n:     # once, when the contradiction is found
            said = ("the sample before the last (one sample of delay: a Jacobi master)" if other
                    else "the last sample (no delay: a Gauss-Seidel master)")
            self.events.append(
                f"timing: the coil currents follow the voltage of {said} on {n} "
                f"informative samples in a row, but delay_steps = {st.delay}; the magnet may be "
                f"lost: set delay_steps = {other}, or -1 (auto) to follow the host")
        return st.delay

    def _repredict(self, delay: int) -> None:
        """The observers' last prediction made again with the voltage that acted under ``delay``."""
        st = self.state
        if st.law.mode is None or len(st.outputs) < 2:
            return
        law.repredict(self.design(st.law.mode), st.law, st.outputs[1] if delay else st.outputs[0])

    def _retime(self, period: float, delay: int) -> None:
        """Stage 5: the design for another sample period [s] or delay (0/1) (``law.switch``)."""
        st = self.state
        if period == st.period and delay == st.delay:
            return

        def change():
            st.period, st.delay = period, delay
            self._set_key()
        self._switch(change)

    def _identify_coil(self, gaps, currents, interval: float, paired: bool) -> None:
        """Stage 6: the coils' L and R from the data; the designs follow ``CoilEstimator.decision``.

        ``interval``: the time since the last sample [s]; ``paired``: the timing estimator's data
        favour the delay the voltages are paired with.
        """
        st, est = self.state, self.coil
        if self.sensors.fault != NONE:
            # a reconstructed gap carries its sensor's fault into the flux balance
            est.interrupt()
            return
        out = st.outputs
        est.observe(gaps, currents, interval, st.delay, out[0] if out else None,
                    out[1] if len(out) > 1 else None)
        if st.law.mode is None or not paired:
            # only once the data say the voltage paired with the currents is the one that acted
            return
        found = est.decision(st.coil)      # evidence beyond the dead band (maglev.coil)
        if found is None:
            return
        coil = (coil_id.quantise(found[0]), coil_id.quantise(found[1]))
        try:
            self._model_of(coil)
        except ValueError:
            return      # a coil beyond the parameters' ranges (a nominal near its end): kept
        if coil != st.coil:
            est.adopted()
            self._adopt_coil(coil, found)

    def _adopt_coil(self, coil, found) -> None:
        """Designs for the coil ``coil`` = (L, R) factors [-] (``law.switch``)."""
        st = self.state
        if coil == st.coil:
            return

        def change():
            st.coil = coil
            self._set_model()
        self._switch(change)
        p = self.config.params
        self.events.append(
            f"coil: the measurements give L = {1e3 * p.L * found[0]:.4g} mH and R = "
            f"{p.R * found[1]:.4g} ohm ({found[0]:.3g} and {found[1]:.3g} of the nominal "
            f"{1e3 * p.L:.4g} mH, {p.R:.4g} ohm): the designs are now made for "
            f"{coil[0]:.4g} and {coil[1]:.4g} of them")

    def _reschedule(self, gz, iz, mode) -> bool:
        """Stage 8: follow the operating point; on a change of cell, ``law.switch``."""
        st, c = self.state, self.config
        a = self._sched
        sg, si = st.sched
        sg += a * (gz - sg)
        si += a * (iz - si)
        st.sched = (sg, si)
        if not c.integral and mode != ZERO_POWER:
            # The law without integral (eq. 17) is positional, with no integral state to absorb a
            # change of cell: it keeps the design of the cell it started in.
            return False
        if schedule.within(self._cell_test, sg, si):
            return False
        new = c.schedule_cell(sg, si)
        if new == st.cell:
            return False

        def change():
            st.cell = new
            self._set_key()
        self._switch(change)
        return True
