"""Generic pythonfmu plumbing, written once for the three FMUs.

A model's slave declares its variables in a table (``VARIABLES``) and supplies
the model's class (``MODEL``, whose ``from_parameters`` builds the
plain-Python model from the parameter values, at the end of initialisation:
``create_model()``) and ``compute(t, h)`` (advance the model over one
communication step and write the outputs). Everything else is here:

- registration of the variables with pythonfmu, with descriptions and
  variabilities (the units, min/max, Outputs and InitialUnknowns of
  modelDescription.xml are written by ``build_fmu.model_description`` from
  the same table, after pythonfmu's build: this module writes no XML);
- the FMI state machine, explicit (below);
- parameter checks at initialisation: a bad parameter (out of its range, or
  a non-finite value refused when it was set) fails exitInitializationMode
  with a log message naming it and its allowed range;
- input checks: a NaN or infinite input is refused and logged, the last
  valid value is kept, and the next doStep is refused, so no NaN ever
  reaches the model or an output;
- a step size that is not a finite positive number or that the model does not
  serve, a fixed parameter set after initialisation, any exception from the
  model, and a step that would give a non-finite output: logged as an error,
  the step refused, the state left as it was before the step (a following
  doStep goes on from there);
- getFMUstate / setFMUstate of the whole state, the model's internal states
  included (pythonfmu's own saves only the registered variables).

The FMI states and the calls allowed in each, as the Reference-FMUs' state
masks (``src/fmi2Functions.c``) keep them: ``STATES`` are bit flags, ``ALLOWED``
maps each call to the states it is allowed in, and ``ModelSlave._allowed`` is
the one place that checks a call against it and logs a refusal naming the call
and the state.

===========================  =====  =====  =====  ======  =====  =====================
call                         inst.  init   step   init    term.  then
                                    mode   compl. failed
===========================  =====  =====  =====  ======  =====  =====================
setupExperiment              yes                                 (same state)
enterInitializationMode      yes                                 initialization mode
exitInitializationMode              yes                          step complete, or
                                                                 initialisation failed
doStep                                     yes                   step complete
terminate                                  yes    yes            terminated
set an input                 yes    yes    yes    yes
set a fixed parameter        yes    yes
set an output (never)
get, get/setFMUstate         yes    yes    yes    yes     yes    (setFMUstate: the
                                                                 state saved)
===========================  =====  =====  =====  ======  =====  =====================

"Initialisation failed" is this FMU's own state: pythonfmu's exitInitializationMode
cannot fail, so the slave logs the reason as an error and stays here; every
call a host may make there is allowed, except doStep, which is refused with
the reason of the failure. A refused doStep leaves the FMU where it was, in
step complete (FMI 2.0 would move to stepFailed): the state is that before the
step, and a master may roll back with setFMUstate, change what was wrong and
step again, or terminate. Getters are allowed in every state (pythonfmu
answers them from the variables, start values before initialisation), so they
carry no check: the fast paths stay fast.

What status each case gets. pythonfmu 0.7 itself turns any Python exception,
in any FMI call, into fmi2Fatal (and its handler then releases the slave's
Python objects twice, which crashes the host later), a doStep that returns
False into fmi2Discard, and everything else into fmi2OK; with loggingOn false
it drops every message. So no call of these FMUs ever lets an exception out,
and the FMI guard that ``build_fmu.guard`` compiles in front of pythonfmu's
binary gives the host the statuses of the FMI standard: a call during which
the slave logged an error returns fmi2Error, and errors are logged whatever
the host's loggingOn. What a host sees through the guard:

=============================================  ==================  ===================
case                                           the call returns    logged as
=============================================  ==================  ===================
NaN/inf input or parameter, setting an output  fmi2Warning         fmi2Warning, naming
or a fixed parameter after initialisation,     (refused, value     the variable (and
any set after terminate                        kept)               the state)
the next doStep                                fmi2Error           fmi2Error
bad parameter at exitInitializationMode        fmi2Error           fmi2Error, naming it
every doStep after that                        fmi2Error           fmi2Error
doStep in another state than step complete,    fmi2Error           fmi2Error
bad or unserved step size, model ValueError,
non-finite output, overflow
setupExperiment, enter/exitInitialization-     fmi2Error (no       fmi2Error, naming
Mode or terminate in a state not allowed       change)             the call and state
a model bug (any other exception) in doStep    fmi2Error           fmi2Error + trace
model warnings (``warn``)                      fmi2OK              fmi2Warning
=============================================  ==================  ===================

Without the guard (pythonfmu's own binary, as on win64) the same cases return
fmi2OK or fmi2Discard, with the same messages when the host turned logging on.

An error logged during a call is the call's failure for the project's master
(``cosim.engine.fmu.CheckedFMU``); another host sees it in its log and at the first
doStep. Every message names the FMU's variable and what is wrong with it.

This module is bundled inside each FMU next to the model package, under a
name unique to that FMU (see ``build_fmu``).
"""
from __future__ import annotations

import json
import math
import traceback
from operator import attrgetter
from dataclasses import dataclass
from dataclasses import fields as _fields
from dataclasses import is_dataclass as _is_dataclass

from pythonfmu import Fmi2Slave as _PythonFmuSlave
from pythonfmu import Integer, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability


@dataclass(frozen=True)
class Var:
    """One variable of an FMU's interface.

    Attributes
    ----------
    name : str
        Name in modelDescription.xml.
    causality : str
        "parameter", "input" or "output".
    start : float or int
        Start value (the default of a parameter or input).
    unit : str
        SI unit of a Real ("1" for dimensionless, "" for an Integer).
    description : str
        What it is, with its sign convention.
    integer : bool
        An Integer rather than a Real.
    tunable : bool
        A parameter that may change after initialisation.
    min, max : float or int or None
        Smallest and largest value the model accepts (FMI 2.0's inclusive
        ``min`` and ``max``), None where it checks no constant bound.
    allowed : str
        The allowed values as the model's checks write them (with the ends
        that depend on other parameters), "" if any; for the documentation.
    """

    name: str
    causality: str
    start: float
    unit: str
    description: str
    integer: bool = False
    tunable: bool = False
    min: float | None = None
    max: float | None = None
    allowed: str = ""


def parameter_vars(params, prefix: str = "", **descriptions) -> tuple:
    """The ``Var`` of each parameter of a ``maglev.metadata.ParameterTable`` (or any
    iterable of ``Param``): name, default, unit, range from its metadata; the
    description is ``prefix`` + the parameter's own, unless given by name in
    ``descriptions``."""
    return tuple(Var(p.name, "parameter", p.default, p.unit,
                     descriptions.get(p.name, prefix + p.description), integer=p.integer,
                     min=p.fmi_min, max=p.fmi_max, allowed=p.allowed())
                 for p in params)


_CAUSALITY = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
              "output": Fmi2Causality.output}

# -- the FMI states, as bit flags (the Reference-FMUs' state masks) --------------------
INSTANTIATED = 1 << 0
INITIALIZATION_MODE = 1 << 1
STEP_COMPLETE = 1 << 2
INIT_FAILED = 1 << 3        # exitInitializationMode failed (the host was told fmi2OK)
TERMINATED = 1 << 4

STATES = {INSTANTIATED: "instantiated", INITIALIZATION_MODE: "initialization mode",
          STEP_COMPLETE: "step complete", INIT_FAILED: "initialisation failed",
          TERMINATED: "terminated"}
_ANY = INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE | INIT_FAILED | TERMINATED
_RUNNING = STEP_COMPLETE | INIT_FAILED      # where the host believes the FMU is stepping

#: Call -> the states it is allowed in (see the module's table).
ALLOWED = {
    "setupExperiment": INSTANTIATED,
    "enterInitializationMode": INSTANTIATED,
    "exitInitializationMode": INITIALIZATION_MODE,
    "doStep": STEP_COMPLETE,
    "terminate": _RUNNING,
    "set input": INSTANTIATED | INITIALIZATION_MODE | _RUNNING,
    "set fixed parameter": INSTANTIATED | INITIALIZATION_MODE,
    "set tunable parameter": INSTANTIATED | INITIALIZATION_MODE | _RUNNING,
    "set output": 0,
    "get": _ANY,
    "getFMUstate": _ANY,
    "setFMUstate": _ANY,
}
_SET_INPUT = ALLOWED["set input"]

#: Why a call is refused in a state, where there is more to say than its name.
_WHY = {
    ("doStep", INSTANTIATED): "doStep called before initialisation (exitInitializationMode "
                              "has not succeeded)",
    ("doStep", INITIALIZATION_MODE): "doStep called before initialisation "
                                     "(exitInitializationMode has not succeeded)",
    ("doStep", TERMINATED): "doStep called after terminate",
}


#: How many sets of value references ``get_real`` keeps a reader for (a master asks for a few).
_READS_KEPT = 64


def _tuple_getter(names):
    """A function of an object: the tuple of its attributes ``names`` (``operator.attrgetter``,
    a tuple for one name and for none too)."""
    if len(names) == 1:
        one = attrgetter(names[0])
        return lambda obj: (one(obj),)
    if not names:
        return lambda obj: ()
    return attrgetter(*names)

class ModelSlave(_PythonFmuSlave):
    """Base of the three slaves. Subclasses set VARIABLES, DESCRIPTION and MODEL (and
    DEFAULT_EXPERIMENT where it differs) and implement ``compute``."""

    VARIABLES: tuple = ()
    DESCRIPTION: str = ""
    #: The plain-Python model's class; ``create_model`` makes it with its
    #: ``from_parameters`` (the one mapping of the FMU's parameters onto the model).
    MODEL = None
    #: (start, stop, step) of the DefaultExperiment [s].
    DEFAULT_EXPERIMENT: tuple = (0.0, 1.0, 1e-3)
    #: Outputs' dependencies on inputs within a step (default: none, so no
    #: master sees an algebraic loop: all outputs come from states, samples
    #: or time); written into modelDescription.xml by build_fmu.
    OUTPUT_DEPENDENCIES: dict = {}

    author = "maglev-fmu project"
    license = "MIT"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = self.DESCRIPTION
        self.default_experiment = DefaultExperiment(*self.DEFAULT_EXPERIMENT)
        self._vars = {v.name: v for v in self.VARIABLES}
        self._state = INSTANTIATED
        #: why exitInitializationMode failed (in INIT_FAILED), else None
        self._init_error: str | None = None
        #: start time given by setupExperiment [s]
        self.start_time = 0.0
        self._pending_errors: list[str] = []
        self._refused_parameters: list[str] = []
        self._real_outputs = tuple(v.name for v in self.VARIABLES
                                   if v.causality == "output" and not v.integer)
        self.model = None
        #: the parameter values the model was made with (None: no model)
        self._model_parameters: dict | None = None
        for v in self.VARIABLES:
            setattr(self, v.name, int(v.start) if v.integer else float(v.start))
            self._register(v)
        # value reference -> name, and which references take the fast paths below
        self._names = tuple(v.name for v in self.VARIABLES)
        assert all(self.vars[vr].name == name for vr, name in enumerate(self._names))
        self._is_real = tuple(not v.integer for v in self.VARIABLES)
        self._fast_input = tuple(v.causality == "input" and not v.integer for v in self.VARIABLES)
        self._no_fast = (False,) * len(self.VARIABLES)
        self._outputs = tuple(v.name for v in self.VARIABLES if v.causality == "output")
        # the outputs' values as a tuple, read by one call (a doStep reads them twice)
        self._output_values = _tuple_getter(self._outputs)
        self._real_output_values = _tuple_getter(self._real_outputs)
        #: get_real's readers, by the tuple of value references asked for (at most _READS_KEPT)
        self._real_reads = {}
        #: name -> the row of ALLOWED that setting it is
        self._set_kind = {v.name: ("set output" if v.causality == "output" else
                                   "set input" if v.causality == "input" else
                                   "set tunable parameter" if v.tunable else "set fixed parameter")
                          for v in self.VARIABLES}

    # -- the state machine: the one place a call is checked against ALLOWED -------------
    @property
    def state(self) -> str:
        """Name of the present FMI state."""
        return STATES[self._state]

    def _allowed(self, call: str, t=None, name: str | None = None) -> bool:
        """Whether ``call`` (a key of ALLOWED) is allowed in the present state; if not,
        log the refusal, naming the call and the state.

        A refused doStep (``t``: its communication point) is logged with
        fmi2Discard status (do_step then returns False); a refused set (``name``:
        the variable) with fmi2Warning, and reported again by the next doStep
        (fmi2Discard); any other refused call with fmi2Error (pythonfmu cannot
        return it; the call is ignored).
        """
        if ALLOWED[call] & self._state:
            return True
        message = f"{call} is not allowed in state {self.state}"
        if call == "doStep":
            if self._state == INIT_FAILED:
                reason = (f"doStep called before initialisation (exitInitializationMode has not "
                          f"succeeded: {self._init_error})")
            else:
                reason = _WHY.get((call, self._state))
            self._refuse_step(t, f"{reason}; {message}" if reason else message)
        elif name is not None:
            self._refuse(f"{self._set_refusal(name)}; {message}")
        else:
            self.log(f"{self.modelName}: fmi2{call[0].upper()}{call[1:]} refused: {message}",
                     Fmi2Status.error)
        return False

    def _set_refusal(self, name: str) -> str:
        """What is wrong with setting variable ``name`` now."""
        v = self._vars[name]
        if v.causality == "output":
            return f"{name} is an output and cannot be set"
        if v.causality == "parameter" and self._state & (_RUNNING | TERMINATED):
            return (f"parameter {name} is fixed and cannot be set after initialisation "
                    f"(kept {getattr(self, name)!r})")
        return f"{v.causality} {name} cannot be set now (kept {getattr(self, name)!r})"

    def _register(self, v: Var) -> None:
        kind = Integer if v.integer else Real
        causality = _CAUSALITY[v.causality]
        if v.causality == "parameter":
            variability = Fmi2Variability.tunable if v.tunable else Fmi2Variability.fixed
            initial = None
        else:
            variability = Fmi2Variability.discrete if v.integer else Fmi2Variability.continuous
            initial = Fmi2Initial.calculated if v.causality == "output" else None
        name = v.name
        self.register_variable(kind(name, causality=causality, variability=variability,
                                    initial=initial, description=v.description,
                                    getter=lambda: getattr(self, name),
                                    setter=lambda value: self._set(name, value)))

    def _set(self, name: str, value) -> None:
        if not self._allowed(self._set_kind[name], name=name):
            return
        v = self._vars[name]
        if not v.integer and not (isinstance(value, (int, float)) and math.isfinite(value)):
            self._refuse(f"{v.causality} {name} = {value!r} is not a finite number; "
                         f"the last valid value {getattr(self, name)!r} is kept",
                         parameter=v.causality == "parameter")
            return
        setattr(self, name, int(value) if v.integer else float(value))

    def _refuse(self, message: str, parameter: bool = False) -> None:
        """Log a refused value; the next doStep reports it with fmi2Discard.

        A parameter refused before initialisation makes exitInitializationMode
        fail instead: the model must not run with a value the user did not
        mean.
        """
        self.log(message, Fmi2Status.warning)
        if parameter and self._state & (INSTANTIATED | INITIALIZATION_MODE):
            self._refused_parameters.append(message)
        elif message not in self._pending_errors:
            self._pending_errors.append(message)

    def warn(self, message: str) -> None:
        """Log a warning of the model (the call still returns fmi2OK)."""
        self.log(message, Fmi2Status.warning)

    # -- life cycle --------------------------------------------------------------
    def values(self, causality: str) -> dict:
        """The present values of all variables of one causality, by name."""
        return {v.name: getattr(self, v.name) for v in self.VARIABLES if v.causality == causality}

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        if self._allowed("setupExperiment"):
            self.start_time = start_time

    def enter_initialization_mode(self):
        if self._allowed("enterInitializationMode"):
            self._state = INITIALIZATION_MODE

    def exit_initialization_mode(self):
        # Never raise into pythonfmu: its C++ handler of a Python exception
        # releases the slave's Python objects and the instance releases them
        # again when it is freed, which corrupts the interpreter (a segfault
        # at a later garbage collection, seen here). A failed initialisation is
        # therefore logged with fmi2Error status, the call returns, and the FMU
        # goes to INIT_FAILED, where every doStep is refused (fmi2Discard) with
        # the same message; the project's master (cosim.engine.fmu.CheckedFMU)
        # treats an error logged during a call as that call's failure.
        if not self._allowed("exitInitializationMode"):
            return
        fail = "exitInitializationMode failed; every doStep will be refused"
        if self._refused_parameters:
            self._fail_initialisation("; ".join(self._refused_parameters))
            self.log(f"{self.modelName}: {self._init_error}: {fail}", Fmi2Status.error)
            return
        try:
            self.model = self.create_model()
            self._model_parameters = self.values("parameter")
            self.compute(None, 0.0)
            bad = self._non_finite_output()
            if bad:
                raise ValueError(f"initial output {bad} is not a finite number")
        except ValueError as err:
            self._fail_initialisation(str(err))
            self.log(f"{self.modelName}: {err}: {fail}", Fmi2Status.error)
        except Exception:
            self._fail_initialisation(traceback.format_exc())
            self.log(f"{self.modelName}: {fail}:\n{self._init_error}", Fmi2Status.error)
        else:
            self._state = STEP_COMPLETE

    def _fail_initialisation(self, why: str) -> None:
        self.model, self._model_parameters = None, None
        self._init_error = why
        self._state = INIT_FAILED

    def terminate(self):
        if self._allowed("terminate"):
            self._state = TERMINATED

    def _non_finite_output(self):
        """'name = value' of the first Real output that is not finite, or None."""
        values = self._real_output_values(self)
        total = sum(values)
        if total - total == 0.0:
            return None     # a finite sum: every value is finite (inf or nan would spread)
        for name, value in zip(self._real_outputs, values):
            if not math.isfinite(value):
                return f"{name} = {value!r}"
        return None         # all finite, their sum beyond the range of floats

    def _refuse_step(self, current_time, message: str) -> bool:
        """Log a refused doStep with fmi2Error status and return False.

        pythonfmu answers the False with fmi2Discard; the FMI guard in front of
        it (``build_fmu.guard``) answers fmi2Error, since an error was logged
        during the call. None of these refusals is mended by retrying the same
        step (what FMI 2.0's fmi2Discard would invite): the state before the
        step is kept, and a master may roll back (setFMUstate), change what was
        wrong and step again.
        """
        self.log(f"step at t = {current_time!r} s refused: {message}", Fmi2Status.error)
        return False

    def do_step(self, current_time: float, step_size: float) -> bool:
        if not self._allowed("doStep", current_time):
            return False
        if self._pending_errors:
            message = "; ".join(self._pending_errors)
            self._pending_errors = []
            return self._refuse_step(current_time, message)
        if not (math.isfinite(current_time) and math.isfinite(step_size) and step_size > 0.0):
            return self._refuse_step(current_time, f"the communication step size {step_size!r} s "
                                               f"(at t = {current_time!r} s) is not a finite "
                                               f"positive number")
        saved = self._step_snapshot()
        try:
            self.compute(current_time, step_size)
            bad = self._non_finite_output()
            if bad:
                raise ValueError(f"the step would give output {bad}; the state before the "
                                 f"step is kept")
        except ValueError as err:
            self._restore_snapshot(saved)
            return self._refuse_step(current_time, str(err))
        except (OverflowError, FloatingPointError) as err:
            # inputs that drive the model out of floating point's range (e.g. 1e300 V)
            self._restore_snapshot(saved)
            return self._refuse_step(current_time, f"the inputs drive the model out of the numeric "
                                               f"range ({type(err).__name__}: {err}); the state "
                                               f"before the step is kept")
        except Exception:  # a bug must not take the host down: report it
            self._restore_snapshot(saved)
            self.log(f"step at t = {current_time!r} s failed:\n{traceback.format_exc()}",
                     Fmi2Status.error)
            return False
        return True

    def _step_snapshot(self):
        """What a step may change: the outputs and the model's state (for a refused step)."""
        return self._output_values(self), self.model_state()

    def _restore_snapshot(self, saved) -> None:
        outputs, model = saved
        for name, value in zip(self._outputs, outputs):
            setattr(self, name, value)
        self.set_model_state(model)

    # -- value access: never raise into pythonfmu (see exit_initialization_mode) ----
    # Real inputs and every get take fast paths (a master calls them at every step);
    # the rest goes through _set with all its checks and messages.
    def set_real(self, vrs, values):
        try:
            names = self._names
            fast = self._fast_input if self._state & _SET_INPUT else self._no_fast
            for vr, value in zip(vrs, values):
                if fast[vr] and value - value == 0.0:      # a finite number (inf, nan fail)
                    setattr(self, names[vr], value)
                elif self._is_real[vr]:
                    self._set(names[vr], value)
                else:
                    self._refuse(f"fmi2SetReal of {names[vr]}, an Integer, refused")
        except Exception as err:
            self._refuse(f"fmi2SetReal of value references {list(vrs)} refused: {err}")

    def get_real(self, vrs):
        try:
            key = tuple(vrs)
            read = self._real_reads.get(key)
            if read is None:
                # a master asks for the same references at every step: checked once
                names, real = self._names, self._is_real
                if not all(real[vr] for vr in key):
                    self._refuse(f"fmi2GetReal of an Integer among {[names[vr] for vr in key]} "
                                 f"refused")
                    return [0.0] * len(key)
                if len(self._real_reads) >= _READS_KEPT:
                    self._real_reads.clear()
                read = self._real_reads[key] = _tuple_getter([names[vr] for vr in key])
            return list(read(self))
        except Exception as err:
            self._refuse(f"fmi2GetReal of value references {list(vrs)} refused: {err}")
            return [0.0] * len(vrs)

    def _guard(self, call, what, vrs, *args):
        try:
            return call(vrs, *args)
        except Exception as err:
            self._refuse(f"{what} of value references {list(vrs)} refused: {err}")
            return None

    def set_integer(self, vrs, values):
        self._guard(super().set_integer, "fmi2SetInteger", vrs, values)

    def get_integer(self, vrs):
        out = self._guard(super().get_integer, "fmi2GetInteger", vrs)
        return out if out is not None else [0] * len(vrs)

    # These FMUs have no Boolean and no String variable: every such call is refused
    # with an error (the guard refuses it before it gets here; without the guard,
    # pythonfmu's own methods would raise, which crashes the host), and harmless
    # values are returned.
    def get_boolean(self, vrs):
        self._wrong_type("fmi2GetBoolean", vrs, "Boolean")
        return [False] * len(vrs)

    def get_string(self, vrs):
        self._wrong_type("fmi2GetString", vrs, "String")
        return [""] * len(vrs)

    def set_boolean(self, vrs, values):
        self._wrong_type("fmi2SetBoolean", vrs, "Boolean")

    def set_string(self, vrs, values):
        self._wrong_type("fmi2SetString", vrs, "String")

    def _wrong_type(self, call: str, vrs, kind: str) -> None:
        try:
            names = [self._names[vr] if 0 <= vr < len(self._names) else f"(no variable {vr})"
                     for vr in vrs]
        except Exception:
            names = ["(unreadable value references)"]
        message = f"{call} of {names} refused: this FMU has no {kind} variable"
        self.log(message, Fmi2Status.error)
        if message not in self._pending_errors:
            self._pending_errors.append(message)

    # -- model hooks ---------------------------------------------------------------
    def create_model(self):
        """Build the model from the parameters (``MODEL.from_parameters``); raise ValueError
        naming a bad one."""
        return self.MODEL.from_parameters(self.values("parameter"))

    def compute(self, current_time, step_size: float) -> None:
        """Advance the model by ``step_size`` (0 at initialisation) and set the outputs."""
        raise NotImplementedError

    def model_state(self):
        """The model's internal state, for getFMUstate: the model's ``get_state()``, or None
        for a model that has no state (no ``get_state``).

        A copy: later steps of the model must not change it.
        """
        get_state = getattr(self.model, "get_state", None)
        return get_state() if get_state is not None else None

    def set_model_state(self, state) -> None:
        """Restore what ``model_state`` returned: the model's ``set_state``, which copies it
        (it may be restored again); nothing for a model without state."""
        if state is not None:
            self.model.set_state(state)

    # -- FMU state -----------------------------------------------------------------
    # The state is the whole FMU: every variable (parameters included), the FMI state,
    # what is pending, and the model's internal state. Set into an instance made with
    # other parameters, the model is rebuilt from the state's parameters first, so it
    # goes on exactly as the instance the state came from.
    def _get_fmu_state(self):
        # model_state() is a copy that later steps do not change, and set_model_state()
        # copies what it is given (the models' get_state / set_state do both), so no
        # deepcopy here
        return {"fmu": self.modelName,
                "vars": {v.name: getattr(self, v.name) for v in self.VARIABLES},
                "state": self._state, "init_error": self._init_error,
                "start_time": self.start_time, "pending": list(self._pending_errors),
                "refused_parameters": list(self._refused_parameters),
                "model_parameters": self._model_parameters, "has_model": self.model is not None,
                "model": self.model_state() if self.model is not None else None}

    def _set_fmu_state(self, state):
        # never raise into pythonfmu (see exit_initialization_mode): a state that cannot
        # be set is refused with an error, and the FMU stays as it was
        try:
            if not isinstance(state, dict) or "invalid" in state:
                why = state.get("invalid") if isinstance(state, dict) else f"a {type(state).__name__}"
                raise ValueError(f"the state is not one of this FMU's states ({why})")
            if state.get("fmu") != self.modelName:
                raise ValueError(f"the state is one of {state.get('fmu')!r}, not of {self.modelName!r}")
            before = self._get_fmu_state()
            try:
                self._apply_fmu_state(state)
            except Exception:
                self._apply_fmu_state(before)
                raise
        except Exception as err:
            detail = str(err) if isinstance(err, ValueError) else traceback.format_exc()
            message = f"fmi2SetFMUstate refused, the FMU is left as it was: {detail}"
            self.log(message, Fmi2Status.error)

    def _apply_fmu_state(self, state) -> None:
        for name, value in state["vars"].items():
            if name in self._vars:
                setattr(self, name, value)
        self._state, self._init_error = state["state"], state["init_error"]
        self.start_time = state["start_time"]
        self._pending_errors = list(state["pending"])
        self._refused_parameters = list(state["refused_parameters"])
        if not state["has_model"]:
            self.model, self._model_parameters = None, None
            return
        wanted = state["model_parameters"]
        if self.model is None or self._model_parameters != wanted:
            # the model as the state's instance made it: from the parameters it had then
            # (the variables just set hold the same values unless a tunable one changed since)
            present = {name: getattr(self, name) for name in wanted}
            for name, value in wanted.items():
                setattr(self, name, value)
            try:
                self.model = self.create_model()
            finally:
                for name, value in present.items():
                    setattr(self, name, value)
            self._model_parameters = dict(wanted)
        self.set_model_state(state["model"])

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        # called by pythonfmu on the class: never raises; a state that cannot be
        # written gives bytes that every instance refuses, naming why
        try:
            return json.dumps({"format": STATE_FORMAT, "state": _encode(state)},
                              allow_nan=True).encode("utf-8")
        except Exception as err:
            return json.dumps({"format": STATE_FORMAT, "invalid": f"serialisation failed: "
                               f"{type(err).__name__}: {err}"}).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        try:
            doc = json.loads(bytes(data).decode("utf-8"))
            if doc.get("format") != STATE_FORMAT:
                return {"invalid": f"not a serialised state of this project's FMUs (format "
                                   f"{doc.get('format')!r}, expected {STATE_FORMAT!r})"}
            if "invalid" in doc:
                return {"invalid": doc["invalid"]}
            return _decode(doc["state"])
        except Exception as err:
            return {"invalid": f"the bytes are no serialised state ({type(err).__name__}: {err})"}


def missing_package_slave(model_name: str, error: ImportError):
    """A stand-in for a slave whose module could not be imported (a package the host lacks).

    pythonfmu 0.7.0 crashes some hosts when the slave's module fails to import
    (libcosim: a segfault after the Python error), so the slave script imports
    the real slave inside ``try`` and, on ImportError, uses this class instead:
    it instantiates, logs an error naming the missing package at every call
    (the FMI guard makes each of those calls fmi2Error) and refuses every
    step, so a host stops at setupExperiment or initialisation with the reason.
    """
    import sys

    missing = getattr(error, "name", None) or str(error)
    message = (f"{model_name} cannot run in this host: its Python code needs the package "
               f"{missing!r}, which the host's Python does not have ({type(error).__name__}: "
               f"{error}; Python {sys.version.split()[0]} at {sys.executable}). Install it there "
               f"(pip install {missing.split('.')[0]}) - a pythonfmu FMU runs in the host's Python "
               f"and brings only pythonfmu and its model code")

    class MissingPackage(_PythonFmuSlave):
        """Refuses every call with the reason its module could not be imported."""

        MESSAGE = message

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.modelName = model_name
            self.log(message, Fmi2Status.error)

        def _fail(self, *args):
            self.log(message, Fmi2Status.error)

        setup_experiment = enter_initialization_mode = exit_initialization_mode = _fail
        terminate = set_real = set_integer = set_boolean = set_string = _fail
        _set_fmu_state = _fail

        def do_step(self, current_time, step_size):
            self.log(message, Fmi2Status.error)
            return False

        def _zeros(self, vrs, zero):
            self.log(message, Fmi2Status.error)
            return [zero] * len(vrs)

        def get_real(self, vrs):
            return self._zeros(vrs, 0.0)

        def get_integer(self, vrs):
            return self._zeros(vrs, 0)

        def get_boolean(self, vrs):
            return self._zeros(vrs, False)

        def get_string(self, vrs):
            return self._zeros(vrs, "")

        def _get_fmu_state(self):
            return {"invalid": message}

        @staticmethod
        def _fmu_state_to_bytes(state) -> bytes:
            return json.dumps({"format": STATE_FORMAT, "invalid": message}).encode("utf-8")

        @staticmethod
        def _fmu_state_from_bytes(data: bytes):
            return {"invalid": message}

    return MissingPackage


#: The package this module is bundled in (``<script>_lib`` inside an FMU): the only one whose
#: classes a serialised state may name.
_OWN_PACKAGE = __name__.rpartition(".")[0] + "." if "." in __name__ else "maglev."

#: Format tag of a serialised FMU state (``ModelSlave._fmu_state_to_bytes``).
STATE_FORMAT = "maglev-fmu-state/1"


def _encode(x):
    """A JSON-ready copy of a state: dicts with string keys, lists, numbers, strings,
    None; tuples, dicts with other keys and numpy values tagged (decoded by _decode)."""
    if x is None or isinstance(x, (bool, int, float, str)):
        return x
    if isinstance(x, list):
        return [_encode(v) for v in x]
    if isinstance(x, tuple):
        return {"__tuple__": [_encode(v) for v in x]}
    if isinstance(x, dict):
        if all(isinstance(k, str) and not k.startswith("__") for k in x):
            return {k: _encode(v) for k, v in x.items()}
        return {"__items__": [[_encode(k), _encode(v)] for k, v in x.items()]}
    module = type(x).__module__
    if _is_dataclass(x) and module.startswith(_OWN_PACKAGE):
        # a model's state class (e.g. the controller's ControllerState), of this FMU's own code
        return {"__dataclass__": f"{module}:{type(x).__qualname__}",
                "fields": {f.name: _encode(getattr(x, f.name)) for f in _fields(x)}}
    if module == "numpy":
        if type(x).__name__ == "ndarray":
            return {"__ndarray__": _encode(x.tolist()), "dtype": str(x.dtype), "shape": list(x.shape)}
        return {"__npscalar__": x.item(), "dtype": str(x.dtype)}
    raise TypeError(f"cannot serialise a {type(x).__name__}")


def _decode(x):
    if isinstance(x, list):
        return [_decode(v) for v in x]
    if not isinstance(x, dict):
        return x
    if "__tuple__" in x:
        return tuple(_decode(v) for v in x["__tuple__"])
    if "__dataclass__" in x:
        import importlib

        module, _, name = x["__dataclass__"].partition(":")
        if not module.startswith(_OWN_PACKAGE):          # only this FMU's own classes
            raise ValueError(f"a state class {x['__dataclass__']!r} not of this FMU")
        cls = getattr(importlib.import_module(module), name)
        return cls(**{k: _decode(v) for k, v in x["fields"].items()})
    if "__items__" in x:
        return {_decode(k): _decode(v) for k, v in x["__items__"]}
    if "__ndarray__" in x:
        import numpy
        return numpy.array(_decode(x["__ndarray__"]), dtype=x["dtype"]).reshape(x["shape"])
    if "__npscalar__" in x:
        import numpy
        return numpy.dtype(x["dtype"]).type(x["__npscalar__"])
    return {k: _decode(v) for k, v in x.items()}
