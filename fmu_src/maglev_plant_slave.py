"""FMU slave of the nonlinear plant, ``MaglevPlant``: a thin adapter around maglev.plant.

The package ``maglev_plant_slave_lib`` is assembled by ``build_fmu`` inside
the FMU (the model package and the generic plumbing, under a name no other
FMU uses). pythonfmu's loader finds the slave class by the text
``class X(Fmi2Slave):``, hence the alias of the generic base.
"""
from maglev_plant_slave_lib.fmi_slave import ModelSlave as Fmi2Slave, Var, parameter_vars
from maglev_plant_slave_lib.maglev.disturbance import DisturbanceOutputs
from maglev_plant_slave_lib.maglev.parameters import (MAGNET_PARAMETERS, PLANT_PARAMETERS,
                                                      MagnetParameters)
from maglev_plant_slave_lib.maglev.plant import MaglevPlant as PlantModel, PlantInputs

_P = MagnetParameters()

VARIABLES = (
    *(Var(f"e{k}", "input", 0.0, "V", f"coil voltage of pole {k}") for k in range(1, 5)),
    Var("F_z", "input", 0.0, "N", "external vertical force on the centre, positive downward"),
    Var("T_alpha", "input", 0.0, "N.m", "external torque, positive in the sense of theta"),
    Var("T_beta", "input", 0.0, "N.m", "external torque, positive in the sense of phi"),
    Var("m_load", "input", 0.0, "kg", "payload mass (0 = none)"),
    Var("x_load", "input", 0.0, "m", "payload position along the alpha axis"),
    Var("y_load", "input", 0.0, "m", "payload position along the beta axis"),
    *(Var(f"gap{k}", "output", _P.z0, "m", f"air gap at pole {k}, pole face to track")
      for k in range(1, 5)),
    *(Var(f"i{k}", "output", 0.0, "A", f"coil current of pole {k}") for k in range(1, 5)),
    Var("z", "output", _P.z0, "m", "gap at the centre"),
    Var("theta", "output", 0.0, "rad", "tilt about the alpha axis; positive lifts poles 2 and 3"),
    Var("phi", "output", 0.0, "rad", "tilt about the beta axis; positive lifts poles 3 and 4"),
    Var("dz", "output", 0.0, "m/s", "rate of the centre gap (positive: falling away from the track)"),
    Var("F_mag", "output", 0.0, "N", "total attractive force of the four poles"),
    Var("P_coil", "output", 0.0, "W", "total copper loss, sum of R i_k^2"),
    Var("contact", "output", 0, "", "0 levitating, 1 touching the track, 2 resting on the landing stops",
        integer=True),
    *parameter_vars(MAGNET_PARAMETERS),
    *parameter_vars(PLANT_PARAMETERS),
)


class MaglevPlant(Fmi2Slave):
    """The nonlinear 3-degree-of-freedom 4-pole hybrid electromagnet below its track."""

    VARIABLES = VARIABLES
    DESCRIPTION = ("Nonlinear plant of the 4-pole hybrid electromagnet (Liu, Yakushi, Koseki): "
                   "per-pole attractive force, coil flux dynamics, rigid body in z, theta, phi, "
                   "track and landing-stop contacts.")
    DEFAULT_EXPERIMENT = (0.0, 1.0, 1e-3)

    def create_model(self):
        v = self.values("parameter")
        params = MagnetParameters(**{name: v[name] for name in MAGNET_PARAMETERS.names()})
        return PlantModel(params, [v[f"pm_scale{k}"] for k in range(1, 5)],
                          z_start=v["z_start"], h_max=v["h_max"])

    def compute(self, current_time, step_size):
        pl = self.model
        if step_size > 0.0:
            pl.step(step_size, PlantInputs((self.e1, self.e2, self.e3, self.e4), DisturbanceOutputs(
                self.F_z, self.T_alpha, self.T_beta, self.m_load, self.x_load, self.y_load)))
        self.gap1, self.gap2, self.gap3, self.gap4 = pl.gaps
        self.i1, self.i2, self.i3, self.i4 = pl.currents
        self.z, self.theta, self.phi, self.dz = pl.x[0], pl.x[1], pl.x[2], pl.x[3]
        self.F_mag = pl.F_mag
        self.P_coil = pl.P_coil
        self.contact = pl.contact

    def model_state(self):
        return self.model.get_state()

    def set_model_state(self, state):
        self.model.set_state(state)
