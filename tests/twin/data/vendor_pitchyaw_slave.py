"""A pythonfmu (FMI 2.0) "vendor" 2-DoF FMU for the tests: the twin's physics, vendor names.

It ships copies of twin/plant.py and twin/plant_2dof.py in the package ``vendor_pitchyaw_physics``
and steps :class:`Aero2PitchYawPlant` as the vendor's model. Inputs ``Vp`` (pitch rotor) and
``Vy`` (yaw rotor) [V]; outputs in degrees (``pitch_deg``, ``yaw_deg``), degrees per second
(``pitch_rate_dps``, ``yaw_rate_dps``), the motor currents ``Ip``, ``Iy`` [A] and the rotor
speeds in rpm (``rotor_p_rpm``, ``rotor_y_rpm``); no power or energy output. Parameters:
the initial state ``pitch_init_deg``, ``pitch_rate_init_dps``, ``yaw_init_deg``,
``yaw_rate_init_dps``, and ``gravity_k`` (= K_sp), ``thrust_k_pitch`` (k_f0), ``thrust_k_yaw``
(k_f1), ``solver_dt`` (inner_step) [s]. Built by pythonfmu 0.7 as it is (no InitialUnknowns,
which fmpy's validation reports).
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from vendor_pitchyaw_physics.plant_2dof import Aero2PitchYawParams, Aero2PitchYawPlant

_RPM = 60.0 / (2.0 * math.pi)  # rpm per rad/s
_PARAMETERS = {  # vendor name: the plant's field (None: an initial state, set at initialization)
    "pitch_init_deg": None,
    "pitch_rate_init_dps": None,
    "yaw_init_deg": None,
    "yaw_rate_init_dps": None,
    "gravity_k": "K_sp",
    "thrust_k_pitch": "k_f0",
    "thrust_k_yaw": "k_f1",
}
_OUTPUTS = ("pitch_deg", "pitch_rate_dps", "yaw_deg", "yaw_rate_dps", "Ip", "Iy")
_OUTPUTS += ("rotor_p_rpm", "rotor_y_rpm")


class VendorPitchYaw(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        defaults = Aero2PitchYawParams()
        for name, field in _PARAMETERS.items():
            setattr(self, name, 0.0 if field is None else getattr(defaults, field))
            self.register_variable(Real(name, **fixed))
        self.solver_dt = 0.01
        self.register_variable(Real("solver_dt", **fixed))
        continuous = dict(variability=Fmi2Variability.continuous)
        for name in ("Vp", "Vy"):
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input, **continuous))
        for name in _OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output, **continuous))
        self._p = None

    def exit_initialization_mode(self):
        params = Aero2PitchYawParams(
            **{f: float(getattr(self, n)) for n, f in _PARAMETERS.items() if f is not None}
        )
        self._p = Aero2PitchYawPlant(params, inner_step=float(self.solver_dt))
        self._p.reset(
            math.radians(self.pitch_init_deg),
            math.radians(self.pitch_rate_init_dps),
            math.radians(self.yaw_init_deg),
            math.radians(self.yaw_rate_init_dps),
        )
        self._publish()

    def do_step(self, current_time, step_size):
        self._p.step(self.Vp, self.Vy, step_size)
        self._publish()
        return True

    def _publish(self):
        p = self._p
        self.pitch_deg, self.pitch_rate_dps = math.degrees(p.theta), math.degrees(p.omega)
        self.yaw_deg, self.yaw_rate_dps = math.degrees(p.psi), math.degrees(p.r)
        self.Ip, self.Iy = p.i0, p.i1
        self.rotor_p_rpm, self.rotor_y_rpm = p.state[4] * _RPM, p.state[5] * _RPM
