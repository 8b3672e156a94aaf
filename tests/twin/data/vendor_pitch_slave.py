"""A pythonfmu (FMI 2.0) "vendor" FMU for the env and CLI tests: same physics, vendor names.

It ships a copy of twin/plant.py as ``vendor_pitch_plant.py``. Pitch in degrees, no power
output, currents ``I_a`` / ``I_b``; parameters ``phi_init`` [deg], ``rate_init`` [rad/s],
``gravity_k`` (= K_sp). Built by pythonfmu 0.7 as it is (no ModelStructure/InitialUnknowns,
which fmpy's validation reports). Two faulty outputs for the bad-signal tests, NaN while the
input is at the amplifier's limit (|Vin| >= 24 V), else equal to their good twins:
``pitch_glitch_deg`` and ``P_glitch`` (the sampled power).
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from vendor_pitch_plant import Aero2Params, Aero2Plant


class VendorPitch(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        self.phi_init, self.rate_init, self.gravity_k = 0.0, 0.0, 0.0204
        for name in ("phi_init", "rate_init", "gravity_k"):
            self.register_variable(Real(name, **fixed))
        self.Vin = 0.0
        self.register_variable(
            Real("Vin", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous)
        )
        for name in ("pitch_deg", "pitch_rate", "I_a", "I_b", "pitch_glitch_deg", "P_glitch"):
            setattr(self, name, 0.0)
            self.register_variable(
                Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous)
            )
        self._p = None

    def exit_initialization_mode(self):
        self._p = Aero2Plant(
            Aero2Params(K_sp=float(self.gravity_k)),
            theta0=math.radians(self.phi_init),
            omega0=float(self.rate_init),
            u=float(self.Vin),
        )
        self._publish()

    def do_step(self, current_time, step_size):
        self._p.step(self.Vin, step_size)
        self._publish()
        return True

    def _publish(self):
        p = self._p
        self.pitch_deg, self.pitch_rate = math.degrees(p.theta), p.omega
        self.I_a, self.I_b = p.i0, p.i1
        limit = abs(self.Vin) >= 24.0
        self.pitch_glitch_deg = math.nan if limit else self.pitch_deg
        self.P_glitch = math.nan if limit else p.power
