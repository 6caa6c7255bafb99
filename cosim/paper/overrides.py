"""The one rule that routes a scenario's overrides ("instance.variable" -> value).

``cosim run NAME --set instance.variable=VALUE`` and every experiment of
``cosim.paper`` (the Bode points of ``cosim.paper.bode`` included) pass their
overrides through ``apply_overrides``: a name the scenario schedules as an
input becomes that constant input, "scenario.<setting>" changes the run, and
every other name is a parameter set before initialisation.
"""
from __future__ import annotations

import dataclasses

from cosim.engine.validation import ScenarioError, unknown_name
from system.scenario import Scenario
from system.wiring import COMPONENTS

#: Keys of the pseudo-instance "scenario" that overrides accept.
SCENARIO_KEYS = ("stop_time", "step", "order", "clocked", "gap_noise", "noise_seed")


def apply_overrides(sc: Scenario, overrides: dict | None, inputs=()) -> Scenario:
    """A copy of ``sc`` with ``overrides`` ("instance.variable" -> value) applied.

    A name that the scenario schedules as an input (controller.z_ref,
    controller.mode), or that is in ``inputs``, becomes that constant input;
    "scenario.stop_time" [s], "scenario.step" [s], "scenario.order",
    "scenario.clocked" (0 or 1: drive the FMI 3.0 clocks), "scenario.gap_noise" [m rms] and
    "scenario.noise_seed" change the run; every other name is set as a parameter before
    initialisation.
    ``sc`` itself is left alone.

    Parameters
    ----------
    sc : system.scenario.Scenario
        The scenario to start from.
    overrides : dict or None
        "instance.variable" -> value.
    inputs : iterable of str
        Further names to route to the inputs (the FMUs' inputs that no
        connection drives), beyond those ``sc`` schedules.

    Raises
    ------
    cosim.engine.validation.ScenarioError
        For a name that is not "instance.variable" with a known instance, or
        an unknown "scenario." setting (the master checks the variables
        themselves when the run starts).
    """
    if not overrides:
        return dataclasses.replace(sc, parameters=dict(sc.parameters), inputs=dict(sc.inputs))
    params, scheduled, run, given_inputs = dict(sc.parameters), dict(sc.inputs), {}, set(inputs)
    for name, value in overrides.items():
        inst, _, var = name.partition(".")
        if inst == "scenario":
            if var not in SCENARIO_KEYS:
                raise ScenarioError(sc.name, [unknown_name("setting of the scenario", var, SCENARIO_KEYS)])
            run[var] = (value if var == "order" else
                        _flag(sc.name, name, value) if var == "clocked" else
                        int(value) if var == "noise_seed" else float(value))
        elif inst not in COMPONENTS or not var:
            raise ScenarioError(sc.name, [f"{name!r} is not 'instance.variable' with instance one of "
                                          f"{', '.join(sorted(COMPONENTS))} (or scenario)"])
        elif name in scheduled or name in given_inputs:
            scheduled[name] = value
        else:
            params[name] = value
    return dataclasses.replace(sc, parameters=params, inputs=scheduled, **run)


def _flag(scenario: str, name: str, value) -> bool:
    """0/1 (or a bool) as a bool; anything else is a ScenarioError."""
    if isinstance(value, bool) or value in (0, 1):
        return bool(value)
    raise ScenarioError(scenario, [f"{name} = {value!r}: allowed 0 (no clocks) or 1 (the master drives "
                                   f"the FMI 3.0 clocks)"])


def free_inputs(fmu_dir) -> set:
    """"instance.variable" of the FMUs' inputs that no connection drives (controller.z_ref, ...).

    Read from the modelDescription.xml of each FMU in ``fmu_dir`` that exists.
    """
    from fmpy import read_model_description

    from system.wiring import CONNECTIONS, fmu_paths
    driven = {(d, dv) for _, _, d, dv in CONNECTIONS}
    out = set()
    for inst, path in fmu_paths(fmu_dir).items():
        if path.is_file():
            out |= {f"{inst}.{v.name}" for v in read_model_description(str(path)).modelVariables
                    if v.causality == "input" and (inst, v.name) not in driven}
    return out
