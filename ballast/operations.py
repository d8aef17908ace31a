"""Operations that a `Simulation` fires on step triggers (loads, writers, callbacks).

An operation says at which steps it wants to act (`next_step`), and `Simulation.run` advances
the compiled core in one call up to the nearest such step, then calls `act` on every operation
due there. So the core never calls back into Python between triggers.

Restarts. An operation with state that a run needs to continue exactly (a servo's gain state,
a load program's phase, a test driver's stage) has a stable `key` and gives that state as a
JSON-able dict (`state`); the checkpoint stores ``{key: state()}`` of every keyed operation
(`Simulation.checkpoint_state`, array ``operations``). `Simulation.restart` reads it back into
``sim.restored_operations``; an operation added to that simulation whose key is there gets
``restore(state)`` and then ``resume(sim)`` instead of ``attach(sim)``. Floats stay exact:
JSON writes a Python float as its shortest round-trip repr, and `pack_floats` stores a long
series as the bytes of its float64 values.

Run-file history. An operation that supplies a history variable of the run file (e.g. a
servo's target ``load``) names it in `provides` and returns its value from `history_values`;
the writer asks `Simulation.history_values`, which collects them.

Example
-------
>>> from ballast.operations import Periodic, Callback
>>> seen = []
>>> op = Callback(lambda sim: seen.append(sim.step), Periodic(100))
>>> op.next_step(0), op.next_step(100)
(100, 200)
"""
from __future__ import annotations

import base64

import numpy as np

from .materials import _finite


def pack_floats(values):
    """A float64 series as text that `unpack_floats` turns back into the same bits (base64 of
    the little-endian bytes: 8 bytes a value, where a decimal repr takes up to 24)."""
    return base64.b64encode(np.asarray(values, dtype="<f8").tobytes()).decode("ascii")


def unpack_floats(text):
    """The float64 array [same units] that `pack_floats` stored."""
    return np.frombuffer(base64.b64decode(text), dtype="<f8").astype(np.float64)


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
    """Base class: override `act`; `attach`, `finish` and `close` are optional.

    Declared interface (the simulation and the writer ask nothing else of an operation):
    `key` and `state`/`restore`/`resume` for restarts, `provides` and `history_values` for
    the run file's history, `bond_events` for break events.
    """

    trigger: Trigger | None = None
    #: stable name of this operation's state in a checkpoint; None: it keeps no state (a
    #: restarted run gets a fresh one). Two operations of one simulation never share a key.
    key: str | None = None
    #: names of the run file's history variables this operation supplies (`history_values`)
    provides: frozenset = frozenset()

    def attach(self, sim):
        """Called once when the operation is added to a simulation."""

    def state(self) -> dict:
        """Everything this operation needs to continue exactly, JSON-able (floats as Python
        floats, which JSON stores exactly; long series through `pack_floats`)."""
        return {}

    def restore(self, state: dict):
        """Take back what `state` gave (called before `resume` on a restarted simulation)."""

    def resume(self, sim):
        """Called instead of `attach` when the operation is added to a restarted simulation
        that held state for its `key` (after `restore`). Default: `attach`."""
        self.attach(sim)

    def history_values(self, sim) -> dict:
        """Values of the history variables named in `provides`, now ({name: value}); a name
        left out is written as missing (NaN) for this sample."""
        return {}

    def bond_events(self, events):
        """Bond breaks since the last call: dict of step, time, bond, mode, position,
        normal_stress, shear_stress (arrays, one row per break)."""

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


class RunRecord(Operation):
    """Carries a JSON-able dict through checkpoints and does nothing else: a scene driver's
    description and progress (what a restart needs to go on with the test), under ``key``."""

    def __init__(self, key, data=None):
        self.key = str(key)
        self.data = dict(data or {})

    def state(self):
        return dict(self.data)

    def restore(self, state):
        self.data = dict(state)
