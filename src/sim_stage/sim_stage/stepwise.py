"""The offline closed loop driven sample by sample through the controller node's own core.

``simulate_stepwise`` runs one ``Scenario`` (sim_stage.scenario) through
force_control.core.controller's ``ControllerCore`` (safety watchdog, time base, law, arm
command), the single-step ``Sensor`` and ``Plant``, from Python: the slow, obviously faithful
path that exists to prove the compiled ``simulate`` (sim_stage.offline) computes the same
``Trajectories``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from force_control.config import DEFAULTS
from force_control.core.controller import ControllerCore
from force_control.core.reference import sampled
from force_control.core.timebase import sample_times_s
from force_control.protocol import STATE_FIELDS
from sim_stage.models.plant import Plant
from sim_stage.models.sensor import Sensor
from sim_stage.scenario import Scenario, Trajectories, empty_records


def simulate_stepwise(scenario: Scenario) -> Trajectories:
    """The same closed loop driven sample by sample through the controller core, Sensor and Plant.

    Sample n is stamped n dt (ns) and arrives at that time; the core's staleness watch runs
    at every sample time, as the node's timer does between samples.
    """
    dt, steps, dt_ns = scenario.dt_s, scenario.steps, scenario.dt_ns
    plant = Plant(scenario.plant, dt)
    sensor = Sensor(scenario.sensor)
    core = ControllerCore(
        replace(
            DEFAULTS,
            law=scenario.law,
            reference=scenario.reference,
            feedforward=scenario.feedforward,
            limits=scenario.limits,
            period_s=dt,
            command=scenario.command,
        )
    )
    t = sample_times_s(steps, dt_ns)
    desired, rate = sampled(scenario.reference, t, dt, scenario.feedforward)
    rows = empty_records(1, steps)
    flags = np.empty((1, steps), dtype=np.int64)
    stop = np.empty((1, steps), dtype=np.int64)
    velocity_field = STATE_FIELDS.index('xd_dot_m_per_s')
    command = 0.0
    sent = plant.rest_command()
    # The reference each sample's law was given: a stale stop ridden through takes its gap out.
    used = np.arange(steps)
    served = -1
    for n in range(steps):
        force, position, velocity, effort, reference, stiffness = plant.observe()
        reading = sensor.measure(force)
        dropped = math.isnan(reading)
        if not dropped:
            rides = core.ride_throughs
            answer = core.sample(n * dt_ns, reading, n * dt_ns, position_m=position)
            assert answer is not None and answer.state is not None  # stamps rise: every sample is controlled
            command, sent = answer.state[velocity_field], answer.command
            if served < 0:
                used[n:] -= n  # the time base starts at the first sample
            elif core.ride_throughs > rides:
                used[n:] -= n - served - 1
            served = n
        core.watch(n * dt_ns, found_sample=not dropped)
        if core.stop:
            command, sent = 0.0, core.held_command  # latched, and there is no reset offline
        core.notices.clear()
        rows['force'][0, n] = force
        rows['measured'][0, n] = reading
        rows['command'][0, n] = command
        rows['arm'][0, n] = sent
        rows['gamma_hat'][0, n] = core.law.gamma_hat
        rows['position'][0, n] = position
        rows['velocity'][0, n] = velocity
        rows['effort'][0, n] = effort
        rows['reference'][0, n] = reference
        rows['stiffness'][0, n] = stiffness
        flags[0, n] = core.law.flags
        stop[0, n] = core.stop
        plant.step(sent * scenario.servo_gain)
    return Trajectories.from_records((scenario,), t, rows, desired[None, used], rate[None, used], flags, stop)
