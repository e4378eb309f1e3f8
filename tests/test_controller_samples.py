"""The controller's compiled step (ccpp_cosim.controller.samples) does what its loops do one
sample at a time: over random input sequences that switch the modes, reset the speed PID,
change the gains and use communication steps shorter and longer than the sample time, every
output of CcppController equals a reference stepped sample by sample through SpeedLoop and
PitchLoop (the model's step as it was written before it was compiled)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccpp_cosim.controller.model import CcppController
from ccpp_cosim.controller.pid import PidGains, PidSettings
from ccpp_cosim.controller.pitch_loop import PitchLoop, PitchSettings
from ccpp_cosim.controller.speed_loop import SpeedLoop

MONITORED = ("v_ref", "enable", "direction", "pulse_rate_1", "pulse_rate_2", "pulse_rate_3",
             "direction_1", "direction_2", "direction_3", "speed_reference_rpm",
             "speed_error_rpm", "L_target_1", "L_target_2", "L_target_3", "L_measured_1",
             "L_measured_2", "L_measured_3", "pitch_in_position")


class SampleBySample:
    """The loops of a controller with default parameters, stepped one sample at a time."""

    def __init__(self, model: CcppController) -> None:
        self.model = model
        self.gains = (model.speed_kp, model.speed_ki, model.speed_kd)
        self.speed = SpeedLoop(self._settings(), model.speed_ramp)
        self.pitch = PitchLoop(PitchSettings())
        self.reset_was = False
        self.done = 0
        self.outputs: dict[str, object] = {}

    def _settings(self) -> PidSettings:
        m = self.model
        return PidSettings(PidGains(m.speed_kp, m.speed_ki, m.speed_kd), m.sample_time,
                           m.v_ref_min, m.v_ref_max, b=m.speed_b, c=m.speed_c,
                           t_filter=m.speed_t_filter, t_track=m.speed_t_track,
                           anti_windup=m.speed_anti_windup, name="speed_")

    def _sample(self) -> None:
        m = self.model
        if (m.speed_kp, m.speed_ki, m.speed_kd) != self.gains:
            self.speed.pid.retune(self._settings())
            self.gains = (m.speed_kp, m.speed_ki, m.speed_kd)
        if m.speed_reset and not self.reset_was:
            self.speed.reset()
        self.reset_was = m.speed_reset
        if m.speed_reset:
            command = self.speed.sample(m.speed_setpoint_rpm, m.hall_speed_rpm, True, m.v_ref_min)
        else:
            command = self.speed.sample(m.speed_setpoint_rpm, m.hall_speed_rpm, m.speed_manual,
                                        m.speed_knob_V)
        rates = (m.manual_pulse_rate_1, m.manual_pulse_rate_2, m.manual_pulse_rate_3)
        directions = (m.manual_direction_1, m.manual_direction_2, m.manual_direction_3)
        pitch = self.pitch.sample((m.collective_cmd, m.cyclic1_cmd, m.cyclic2_cmd),
                                  (m.V_pot_1, m.V_pot_2, m.V_pot_3), m.pitch_manual, rates,
                                  directions)
        values = (command.v_ref, command.enable, command.direction, *pitch.rates,
                  *pitch.directions, self.speed.reference_rpm, self.speed.error_rpm,
                  *pitch.targets, *pitch.positions, pitch.in_position)
        self.outputs = dict(zip(MONITORED, values))

    def step(self, t: float, dt: float) -> None:
        ts = self.model.sample_time
        tolerance = 1e-9 * ts
        self.done = max(self.done, math.ceil((t - tolerance) / ts))
        while self.done * ts < t + dt - tolerance:
            self._sample()
            self.done += 1


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_compiled_step_equals_the_loops_sample_by_sample(seed: int) -> None:
    rng = np.random.default_rng(seed)
    model = CcppController()
    model.initialize(0.0)
    reference = SampleBySample(model)
    t, samples_seen = 0.0, 0
    for k in range(3000):
        if k % 120 == 0:
            model.speed_setpoint_rpm = float(rng.choice([0.0, *rng.uniform(-700, 700, 3)]))
            model.speed_manual = bool(rng.random() < 0.2)
            model.speed_knob_V = float(rng.uniform(0.0, 10.0))
            model.speed_reset = bool(rng.random() < 0.15)
            model.pitch_manual = bool(rng.random() < 0.25)
            model.collective_cmd, model.cyclic1_cmd, model.cyclic2_cmd = (
                float(v) for v in rng.uniform((-29, -20, -20), (29, 20, 20)))
            for j in (1, 2, 3):
                setattr(model, f"manual_pulse_rate_{j}", float(rng.uniform(0.0, 3000.0)))
                setattr(model, f"manual_direction_{j}", int(rng.integers(-1, 2)))
            if rng.random() < 0.3:      # (a derivative makes the filter state matter)
                model.speed_kp, model.speed_ki, model.speed_kd = (
                    float(v) for v in rng.uniform((0.001, 0.001, 0.0), (0.3, 0.3, 1e-4)))
        model.hall_speed_rpm = float(500.0 * math.sin(k / 90.0))
        for j in (1, 2, 3):
            setattr(model, f"V_pot_{j}", float(5.0 + 2.5 * math.sin(k / (40.0 + 7 * j))))
        dt = 1e-3 * float(rng.choice([0.3, 0.7, 1.0, 2.0, 3.5]))
        model.step(t, dt)
        reference.step(t, dt)
        if reference.outputs:
            samples_seen += 1
            assert {name: getattr(model, name) for name in MONITORED} == reference.outputs, k
            assert all(type(getattr(model, name)) is type(value)
                       for name, value in reference.outputs.items()), k
        t += dt
    assert samples_seen > 2500
