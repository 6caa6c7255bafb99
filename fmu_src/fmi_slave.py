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
- parameter checks at initialisation: a bad parameter fails
  exitInitializationMode with a log message naming it and its allowed range
  (pythonfmu turns a Python exception into fmi2Fatal; that is the only
  failing status it can return there);
- input checks: a NaN or infinite input is refused and logged, the last
  valid value is kept, and the next doStep returns fmi2Discard, so no NaN ever
  reaches the model or an output;
- doStep before initialisation, a fixed parameter set after initialisation,
  and any exception from the model: logged, with fmi2Discard, the state left
  as it was before the step;
- getFMUstate / setFMUstate of the whole state, the model's internal states
  included (pythonfmu's own saves only the registered variables).

This module is bundled inside each FMU next to the model package, under a
name unique to that FMU (see ``build_fmu``).
"""
from __future__ import annotations

import copy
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
        self._pending_error = None
        self.model = None
        for v in self.VARIABLES:
            setattr(self, v.name, int(v.start) if v.integer else float(v.start))
            self._register(v)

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
                         f"the last valid value {getattr(self, name)!r} is kept")
            return
        setattr(self, name, int(value) if v.integer else float(value))

    def _refuse(self, message: str) -> None:
        """Log a refused value; the next doStep reports it with fmi2Discard."""
        self.log(message, Fmi2Status.error)
        self._pending_error = message

    # -- life cycle --------------------------------------------------------------
    def values(self, causality: str) -> dict:
        """The present values of all variables of one causality, by name."""
        return {v.name: getattr(self, v.name) for v in self.VARIABLES if v.causality == causality}

    def exit_initialization_mode(self):
        try:
            self.model = self.create_model()
        except ValueError as err:
            self.log(f"{self.modelName}: {err}", Fmi2Status.error)
            raise
        self._initialised = True
        self.compute(None, 0.0)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if not self._initialised:
            self.log("doStep called before initialisation (exitInitializationMode)",
                     Fmi2Status.error)
            return False
        if self._pending_error is not None:
            self.log(f"step at t = {current_time:g} s refused: {self._pending_error}",
                     Fmi2Status.error)
            self._pending_error = None
            return False
        saved = self._get_fmu_state()
        try:
            self.compute(current_time, step_size)
        except ValueError as err:
            self._set_fmu_state(saved)
            self.log(f"step at t = {current_time:g} s refused: {err}", Fmi2Status.error)
            return False
        except Exception:  # a bug must not take the host down: report it
            self._set_fmu_state(saved)
            self.log(f"step at t = {current_time:g} s failed:\n{traceback.format_exc()}",
                     Fmi2Status.error)
            return False
        return True

    # -- model hooks ---------------------------------------------------------------
    def create_model(self):
        """Build the model from the parameters; raise ValueError naming a bad one."""
        raise NotImplementedError

    def compute(self, current_time, step_size: float) -> None:
        """Advance the model by ``step_size`` (0 at initialisation) and set the outputs."""
        raise NotImplementedError

    def model_state(self):
        """The model's internal state, for getFMUstate (default: none)."""
        return None

    def set_model_state(self, state) -> None:
        """Restore what ``model_state`` returned."""

    # -- FMU state -----------------------------------------------------------------
    def _get_fmu_state(self):
        return {"vars": {v.name: getattr(self, v.name) for v in self.VARIABLES},
                "initialised": self._initialised,
                "model": copy.deepcopy(self.model_state()) if self.model is not None else None}

    def _set_fmu_state(self, state):
        for name, value in state["vars"].items():
            setattr(self, name, value)
        self._initialised = state["initialised"]
        if state["model"] is not None:
            if self.model is None:
                self.model = self.create_model()
            self.set_model_state(copy.deepcopy(state["model"]))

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
