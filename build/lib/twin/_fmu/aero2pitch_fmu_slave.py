"""pythonfmu slave of the Aero 2 pitch plant (FMI 2.0 co-simulation).

Packaged by :mod:`twin.exporters.pythonfmu` with a copy of ``twin/plant.py``
renamed ``aero2pitch_plant.py`` (a module name no other FMU will use, since
two pythonfmu FMUs with the same module names collide in one process).
The FMU integrates with RK4 at ``inner_step`` inside ``doStep`` and honours
any communication step size.

The variables are ``FMU_VARIABLES`` of the plant module, registered in its
order, so the value references are the same as those of the C FMU
(``twin/_fmu/aero2pitch.c``), whose model description is written from the
same table.
"""

from aero2pitch_plant import (
    FMU_DEFAULT_EXPERIMENT,
    FMU_DESCRIPTION,
    FMU_VARIABLES,
    PARAMETER_DOC,
    Aero2Params,
    Aero2Plant,
)
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

_KIND = {
    "parameter": dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed),
    "input": dict(causality=Fmi2Causality.input, variability=Fmi2Variability.continuous),
    "output": dict(causality=Fmi2Causality.output, variability=Fmi2Variability.continuous),
}


class Aero2Pitch(Fmi2Slave):
    author = "aero2-mobo-rl"
    description = FMU_DESCRIPTION
    default_experiment = DefaultExperiment(
        start_time=FMU_DEFAULT_EXPERIMENT["startTime"],
        stop_time=FMU_DEFAULT_EXPERIMENT["stopTime"],
        step_size=FMU_DEFAULT_EXPERIMENT["stepSize"],
    )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for var in FMU_VARIABLES:
            setattr(self, var.name, 0.0 if var.start is None else var.start)
            self.register_variable(Real(var.name, description=var.doc, **_KIND[var.causality]))
        self._plant = None

    def exit_initialization_mode(self):
        params = Aero2Params(**{name: float(getattr(self, name)) for name in PARAMETER_DOC})
        self._plant = Aero2Plant(
            params,
            inner_step=float(self.inner_step),
            theta0=float(self.theta0),
            omega0=float(self.omega0),
            u=float(self.u),  # the outputs at t = 0 see the input's (start) value
        )
        self._publish()

    def do_step(self, current_time, step_size):
        self._plant.step(self.u, step_size)
        self._publish()
        return True

    def _publish(self):
        p = self._plant
        self.theta, self.omega, self.w0, self.w1 = p.theta, p.omega, p.w0, p.w1
        self.power, self.i0, self.i1, self.energy = p.power, p.i0, p.i1, p.energy
