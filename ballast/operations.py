"""Operations that a `Simulation` fires on step triggers (loads, writers, callbacks).

An operation says at which steps it wants to act (`next_step`), and `Simulation.run` advances
the compiled core in one call up to the nearest such step, then calls `act` on every operation
due there. So the core never calls back into Python between triggers.

Example
-------
>>> from ballast.operations import Periodic, Callback
>>> seen = []
>>> op = Callback(lambda sim: seen.append(sim.step), Periodic(100))
>>> op.next_step(0), op.next_step(100)
(100, 200)
"""
from __future__ import annotations

from .materials import _finite


class Trigger:
    """Decides at which steps an operation acts."""

    def __call__(self, step: int) -> bool:
        raise NotImplementedError

    def next_step(self, step: int) -> int:
        """The first step strictly after ``step`` at which the trigger fires."""
        s = step + 1
        while not self(s):
            s += 1
        return s


class Periodic(Trigger):
    """Fires when ``(step - phase) % period == 0`` and ``step >= phase``."""

    def __init__(self, period: int, phase: int = 0):
        if int(period) != period or period < 1:
            raise ValueError(f"period must be a positive integer number of steps, got {period!r}")
        if int(phase) != phase or phase < 0:
            raise ValueError(f"phase must be a non-negative integer, got {phase!r}")
        self.period, self.phase = int(period), int(phase)

    def __call__(self, step):
        return step >= self.phase and (step - self.phase) % self.period == 0

    def next_step(self, step):
        if step < self.phase:
            return self.phase
        return step + self.period - (step - self.phase) % self.period


class Operation:
    """Base class: override `act`; `attach`, `finish` and `close` are optional."""

    trigger: Trigger | None = None

    def attach(self, sim):
        """Called once when the operation is added to a simulation."""

    def start(self, sim):
        """Called at the start of every `Simulation.run` call, before the first step."""

    def next_step(self, step: int):
        """First step after ``step`` at which this operation acts (None: never)."""
        return None if self.trigger is None else self.trigger.next_step(step)

    def act(self, sim):
        """Do the operation's work at the current step of ``sim``."""

    def finish(self, sim):
        """Called when a `run` call ends, normally or by an exception (flush files here)."""

    def close(self):
        """Release files and resources."""


class Callback(Operation):
    """Call ``function(sim)`` on a trigger (an int is a period in steps)."""

    def __init__(self, function, trigger):
        self.function = function
        self.trigger = Periodic(trigger) if isinstance(trigger, int) else trigger

    def act(self, sim):
        self.function(sim)


class ExternalForce(Operation):
    """Hold a constant external force [N] on the given spheres (set once when attached)."""

    def __init__(self, spheres, force):
        self.spheres = spheres
        self.force = [_finite(f, "force") for f in force]

    def attach(self, sim):
        sim.spheres.external_force[self.spheres] = self.force
