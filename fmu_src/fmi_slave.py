"""Generic pythonfmu plumbing, written once for the three FMUs.

A model's slave declares its variables in a table (``VARIABLES``) and supplies
two methods: ``create_model()`` (build the plain-Python model from the
parameter values, at the end of initialisation) and ``compute(t, h)`` (advance
the model over one communication step and write the outputs). Everything else
is here:

- registration of the variables with pythonfmu, with units, descriptions and
  variabilities, and a modelDescription.xml that ``fmpy validate`` accepts
  (UnitDefinitions, units on every Real, Outputs with their real
  dependencies, InitialUnknowns), written by ``to_xml`` at build time;
- parameter checks at initialisation: a bad parameter (out of its range, or
  a non-finite value refused when it was set) fails exitInitializationMode
  with a log message naming it and its allowed range;
- input checks: a NaN or infinite input is refused and logged, the last
  valid value is kept, and the next doStep returns fmi2Discard, so no NaN ever
  reaches the model or an output;
- doStep before initialisation, a step size that is not a finite positive
  number, a fixed parameter set after initialisation, any exception from the
  model, and a step that would give a non-finite output: logged, with
  fmi2Discard, the state left as it was before the step (a following doStep
  goes on from there);
- getFMUstate / setFMUstate of the whole state, the model's internal states
  included (pythonfmu's own saves only the registered variables).

What status each case gets. pythonfmu 0.7 turns any Python exception, in
any FMI call, into fmi2Fatal, and a doStep that returns False into
fmi2Discard; it has no way to return fmi2Error or fmi2Warning. Worse, its
handler of an exception releases the slave's Python objects twice, which
crashes the host later (seen here as a segfault at garbage collection), so
no call of these FMUs ever lets an exception out. So:

=============================================  ==================  ===================
case                                           the call returns    logged as
=============================================  ==================  ===================
NaN/inf input or parameter, setting an output  fmi2OK (refused,    fmi2Warning, naming
or a fixed parameter after initialisation      value kept)         the variable
the next doStep                                fmi2Discard         fmi2Discard
bad parameter at exitInitializationMode        fmi2OK (see below)  fmi2Error, naming it
every doStep after that                        fmi2Discard         fmi2Discard
doStep before initialisation, bad step size,   fmi2Discard         fmi2Discard
model ValueError, non-finite output, overflow
a model bug (any other exception) in doStep    fmi2Discard         fmi2Error + trace
model warnings (``warn``)                      fmi2OK              fmi2Warning
=============================================  ==================  ===================

An error logged during a call is the call's failure for the project's master
(``cosim.engine.fmu.CheckedFMU``); another host sees it in its log and at the first
doStep. Every message names the FMU's variable and what is wrong with it. The FMU is
tolerant after fmi2Discard: its state is that before the refused step, and a
master may retry (or roll back with setFMUstate, or terminate).

This module is bundled inside each FMU next to the model package, under a
name unique to that FMU (see ``build_fmu``).
"""
from __future__ import annotations

import math
import traceback
from dataclasses import dataclass
from xml.etree.ElementTree import Element, SubElement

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
    """

    name: str
    causality: str
    start: float
    unit: str
    description: str
    integer: bool = False
    tunable: bool = False


_CAUSALITY = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
              "output": Fmi2Causality.output}


class ModelSlave(_PythonFmuSlave):
    """Base of the three slaves. Subclasses set VARIABLES, DESCRIPTION and
    DEFAULT_EXPERIMENT and implement ``create_model`` and ``compute``."""

    VARIABLES: tuple = ()
    DESCRIPTION: str = ""
    #: (start, stop, step) of the DefaultExperiment [s].
    DEFAULT_EXPERIMENT: tuple = (0.0, 1.0, 1e-3)
    #: Outputs' dependencies on inputs within a step (default: none, so no
    #: master sees an algebraic loop: all outputs come from states, samples
    #: or time).
    OUTPUT_DEPENDENCIES: dict = {}

    author = "maglev-fmu project"
    license = "MIT"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = self.DESCRIPTION
        self.default_experiment = DefaultExperiment(*self.DEFAULT_EXPERIMENT)
        self._vars = {v.name: v for v in self.VARIABLES}
        self._initialised = False
        self._pending_errors: list[str] = []
        self._refused_parameters: list[str] = []
        self._real_outputs = tuple(v.name for v in self.VARIABLES
                                   if v.causality == "output" and not v.integer)
        self.model = None
        for v in self.VARIABLES:
            setattr(self, v.name, int(v.start) if v.integer else float(v.start))
            self._register(v)
        # value reference -> name, and which references take the fast paths below
        self._names = tuple(v.name for v in self.VARIABLES)
        assert all(self.vars[vr].name == name for vr, name in enumerate(self._names))
        self._is_real = tuple(not v.integer for v in self.VARIABLES)
        self._fast_input = tuple(v.causality == "input" and not v.integer for v in self.VARIABLES)
        self._outputs = tuple(v.name for v in self.VARIABLES if v.causality == "output")

    # -- registration ----------------------------------------------------------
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
        v = self._vars[name]
        if v.causality == "output":
            self._refuse(f"{name} is an output and cannot be set")
            return
        if v.causality == "parameter" and self._initialised and not v.tunable:
            self._refuse(f"parameter {name} is fixed and cannot be set after initialisation "
                         f"(kept {getattr(self, name)!r})")
            return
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
        if parameter and not self._initialised:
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

    def exit_initialization_mode(self):
        # Never raise into pythonfmu: its C++ handler of a Python exception
        # releases the slave's Python objects and the instance releases them
        # again when it is freed, which corrupts the interpreter (a segfault
        # at a later garbage collection, seen here). A failed initialisation is
        # therefore logged with fmi2Error status, the call returns, and every
        # doStep is refused (fmi2Discard) with the same message; the project's
        # master (cosim.engine.fmu.CheckedFMU) treats an error logged during a call
        # as that call's failure.
        fail = "exitInitializationMode failed; every doStep will be refused"
        self._init_error = None
        if self._refused_parameters:
            self._init_error = "; ".join(self._refused_parameters)
            self.log(f"{self.modelName}: {self._init_error}: {fail}", Fmi2Status.error)
            return
        try:
            self.model = self.create_model()
            self._initialised = True
            self.compute(None, 0.0)
            bad = self._non_finite_output()
            if bad:
                raise ValueError(f"initial output {bad} is not a finite number")
        except ValueError as err:
            self._initialised = False
            self.model = None
            self._init_error = str(err)
            self.log(f"{self.modelName}: {err}: {fail}", Fmi2Status.error)
        except Exception:
            self._initialised = False
            self.model = None
            self._init_error = traceback.format_exc()
            self.log(f"{self.modelName}: {fail}:\n{self._init_error}", Fmi2Status.error)

    def _non_finite_output(self):
        """'name = value' of the first Real output that is not finite, or None."""
        for name in self._real_outputs:
            value = getattr(self, name)
            if not math.isfinite(value):
                return f"{name} = {value!r}"
        return None

    def _discard(self, current_time, message: str) -> bool:
        self.log(f"step at t = {current_time!r} s refused: {message}", Fmi2Status.discard)
        return False

    def do_step(self, current_time: float, step_size: float) -> bool:
        if not self._initialised:
            why = getattr(self, "_init_error", None)
            return self._discard(current_time, "doStep called before initialisation "
                                               "(exitInitializationMode has not succeeded"
                                               + (f": {why})" if why else ")"))
        if self._pending_errors:
            message = "; ".join(self._pending_errors)
            self._pending_errors = []
            return self._discard(current_time, message)
        if not (math.isfinite(current_time) and math.isfinite(step_size) and step_size > 0.0):
            return self._discard(current_time, f"the communication step size {step_size!r} s "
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
            return self._discard(current_time, str(err))
        except (OverflowError, FloatingPointError) as err:
            # inputs that drive the model out of floating point's range (e.g. 1e300 V)
            self._restore_snapshot(saved)
            return self._discard(current_time, f"the inputs drive the model out of the numeric "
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
        return tuple(getattr(self, n) for n in self._outputs), self.model_state()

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
            names, fast = self._names, self._fast_input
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
            names, real = self._names, self._is_real
            out = [getattr(self, names[vr]) for vr in vrs]
            if not all(real[vr] for vr in vrs):
                self._refuse(f"fmi2GetReal of an Integer among {[names[vr] for vr in vrs]} refused")
                return [0.0] * len(vrs)
            return out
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

    def set_boolean(self, vrs, values):
        self._guard(super().set_boolean, "fmi2SetBoolean", vrs, values)

    def get_integer(self, vrs):
        out = self._guard(super().get_integer, "fmi2GetInteger", vrs)
        return out if out is not None else [0] * len(vrs)

    # -- model hooks ---------------------------------------------------------------
    def create_model(self):
        """Build the model from the parameters; raise ValueError naming a bad one."""
        raise NotImplementedError

    def compute(self, current_time, step_size: float) -> None:
        """Advance the model by ``step_size`` (0 at initialisation) and set the outputs."""
        raise NotImplementedError

    def model_state(self):
        """The model's internal state, for getFMUstate (default: none).

        A copy: later steps of the model must not change it.
        """
        return None

    def set_model_state(self, state) -> None:
        """Restore what ``model_state`` returned, copying it (it may be restored again)."""

    # -- FMU state -----------------------------------------------------------------
    def _get_fmu_state(self):
        # model_state() is a copy that later steps do not change, and set_model_state()
        # copies what it is given (the models' get_state / set_state do both), so no
        # deepcopy here: this snapshot is also taken before every doStep, for the rollback
        # of a refused step, and a deepcopy of the controller's state costs more than the
        # controller's sample itself
        return {"vars": {v.name: getattr(self, v.name) for v in self.VARIABLES},
                "initialised": self._initialised,
                "model": self.model_state() if self.model is not None else None}

    def _set_fmu_state(self, state):
        for name, value in state["vars"].items():
            setattr(self, name, value)
        self._initialised = state["initialised"]
        if state["model"] is not None:
            if self.model is None:
                self.model = self.create_model()
            self.set_model_state(state["model"])

    # -- modelDescription.xml --------------------------------------------------------
    def to_xml(self, model_options=dict()) -> Element:
        root = super().to_xml(model_options)
        units = sorted({v.unit for v in self.VARIABLES if not v.integer and v.unit})
        defs = Element("UnitDefinitions")
        for u in units:
            SubElement(defs, "Unit", name=u)
        # UnitDefinitions goes before LogCategories / DefaultExperiment
        idx = [c.tag for c in root].index("CoSimulation") + 1
        root.insert(idx, defs)
        mv = root.find("ModelVariables")
        index = {}
        for i, sv in enumerate(mv.findall("ScalarVariable")):
            v = self._vars[sv.get("name")]
            index[v.name] = i + 1
            real = sv.find("Real")
            if real is not None and v.unit:
                real.set("unit", v.unit)
        ms = root.find("ModelStructure")
        for child in list(ms):
            ms.remove(child)
        outputs = [v for v in self.VARIABLES if v.causality == "output"]
        if outputs:
            node = SubElement(ms, "Outputs")
            for v in outputs:
                deps = " ".join(str(index[d]) for d in self.OUTPUT_DEPENDENCIES.get(v.name, ()))
                SubElement(node, "Unknown", index=str(index[v.name]), dependencies=deps)
            # at initialisation the outputs are computed from the parameters
            node = SubElement(ms, "InitialUnknowns")
            for v in outputs:
                SubElement(node, "Unknown", index=str(index[v.name]))
        return root
