"""pythonfmu slave of the Aero 2 pitch plant (FMI 2.0 co-simulation).

Packaged by :mod:`twin.build` together with a copy of ``twin/plant.py``
renamed ``aero2pitch_plant.py`` (a module name no other FMU will use, since
two pythonfmu FMUs with the same module names collide in one process).
The FMU integrates with RK4 at ``inner_step`` inside ``doStep`` and honours
any communication step size.
"""

from aero2pitch_plant import PARAMETER_DOC, Aero2Params, Aero2Plant
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

_OUTPUTS = {
    "theta": "pitch angle [rad], positive = front rotor up",
    "omega": "pitch rate [rad/s]",
    "power": "electrical power drawn by both motors [W]",
    "i0": "armature current of rotor 0 [A]",
    "i1": "armature current of rotor 1 [A]",
    "w0": "speed of rotor 0 [rad/s]",
    "w1": "speed of rotor 1 [rad/s]",
}


class Aero2Pitch(Fmi2Slave):
    author = "aero2-mobo-rl"
    description = "Quanser Aero 2, 1-DoF pitch (yaw locked); input u [V] on rotor 0, -u on rotor 1"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = Aero2Params()
        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        for name, (unit, desc) in PARAMETER_DOC.items():
            setattr(self, name, getattr(defaults, name))
            self.register_variable(Real(name, description=f"{desc} [{unit}]", **fixed))
        self.theta0 = 0.0
        self.omega0 = 0.0
        self.inner_step = 0.01
        self.register_variable(Real("theta0", description="initial pitch angle [rad]", **fixed))
        self.register_variable(Real("omega0", description="initial pitch rate [rad/s]", **fixed))
        self.register_variable(Real("inner_step", description="RK4 integration step [s]", **fixed))
        self.u = 0.0
        self.register_variable(
            Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                 description="motor voltage command [V]")
        )
        for name, desc in _OUTPUTS.items():
            setattr(self, name, 0.0)
            self.register_variable(
                Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                     description=desc)
            )
        self._plant = None

    def exit_initialization_mode(self):
        params = Aero2Params(**{name: float(getattr(self, name)) for name in PARAMETER_DOC})
        self._plant = Aero2Plant(params, inner_step=float(self.inner_step),
                                 theta0=float(self.theta0), omega0=float(self.omega0))
        self._publish()

    def do_step(self, current_time, step_size):
        self._plant.step(self.u, step_size)
        self._publish()
        return True

    def _publish(self):
        p = self._plant
        self.theta, self.omega, self.w0, self.w1 = p.theta, p.omega, p.w0, p.w1
        self.power, self.i0, self.i1 = p.power, p.i0, p.i1
