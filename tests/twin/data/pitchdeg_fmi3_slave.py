"""A second twin FMU for the adapter tests: FMI 3.0, built with pythonfmu3.

It plays a "vendor" FMU: same physics as the built-in twin (it ships a copy
of twin/plant.py as ``pitchdeg_plant.py``), but other variable names and
units, so it can only be driven through a variable map:

* input ``drive``: normalized command, 1 = 24 V,
* outputs ``pitch_deg`` [deg], ``pitch_rate_deg`` [deg/s], ``P_el`` [W]
  (sampled at the communication point), ``P_avg`` [W] (its mean over the
  last communication step), ``E_el_Wh`` [Wh] (energy since initialization),
  ``steps_taken`` (Int32, for the wrong-type test),
* parameters ``stiffness`` (= K_sp) [N m/rad], ``pitch0_deg``, ``rate0_deg``.

Setting ``stiffness`` to a negative value makes initialization fail
(Aero2Params rejects it), and a ``drive`` above 1000 makes ``do_step``
raise: both are used by the failing-call tests.
"""

import math

from pitchdeg_plant import Aero2Params, Aero2Plant
from pythonfmu3 import Float64, Fmi3Causality, Fmi3Slave, Fmi3Variability, Int32


class PitchDeg(Fmi3Slave):
    author = "tests"
    description = "Aero 2 pitch in degrees, normalized drive (test FMU)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.register_variable(
            Float64(
                "time", causality=Fmi3Causality.independent, variability=Fmi3Variability.continuous
            )
        )
        self.stiffness = Aero2Params().K_sp
        self.pitch0_deg = 0.0
        self.rate0_deg = 0.0
        for name in ("stiffness", "pitch0_deg", "rate0_deg"):
            self.register_variable(
                Float64(name, causality=Fmi3Causality.parameter, variability=Fmi3Variability.fixed)
            )
        self.drive = 0.0
        self.register_variable(
            Float64("drive", causality=Fmi3Causality.input, variability=Fmi3Variability.continuous)
        )
        self.pitch_deg = 0.0
        self.pitch_rate_deg = 0.0
        self.P_el = 0.0
        self.P_avg = 0.0
        self.E_el_Wh = 0.0
        for name in ("pitch_deg", "pitch_rate_deg", "P_el", "P_avg", "E_el_Wh"):
            self.register_variable(
                Float64(
                    name, causality=Fmi3Causality.output, variability=Fmi3Variability.continuous
                )
            )
        self.steps_taken = 0
        self.register_variable(
            Int32(
                "steps_taken", causality=Fmi3Causality.output, variability=Fmi3Variability.discrete
            )
        )
        self._plant = None

    def exit_initialization_mode(self):
        params = Aero2Params(K_sp=float(self.stiffness))
        self._plant = Aero2Plant(
            params, theta0=math.radians(self.pitch0_deg), omega0=math.radians(self.rate0_deg)
        )
        self.steps_taken = 0
        self.P_avg = self._plant.power
        self._publish()

    def do_step(self, current_time, step_size):
        if abs(self.drive) > 1000.0:
            raise RuntimeError(f"drive {self.drive} out of range")
        before = self._plant.energy
        self._plant.step(24.0 * self.drive, step_size)
        self.P_avg = (self._plant.energy - before) / step_size
        self.steps_taken += 1
        self._publish()
        return True

    def _publish(self):
        p = self._plant
        self.pitch_deg = math.degrees(p.theta)
        self.pitch_rate_deg = math.degrees(p.omega)
        self.P_el = p.power
        self.E_el_Wh = p.energy / 3600.0
