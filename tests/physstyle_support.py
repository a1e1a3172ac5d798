"""Helpers for the physics-style front-end tests: a small hand-made style, and stand-ins
for the solvers so command-line and file behaviour is tested in milliseconds (the
solvers themselves are tested in tests/ops/test_physstyle*.py)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mocapcli.ops.physstyle import PhysicsStyle


def toy_style(dofs=("LeftUpLeg_x", "LeftUpLeg_y", "LeftLeg_x")) -> PhysicsStyle:
    """A style of a few DOFs with distinct numbers that are short in decimal text (so a
    file round trip is exact, whatever the digits the file keeps)."""
    D = len(dofs)
    k = 100.0 * np.arange(1, D + 1)
    return PhysicsStyle(tuple(dofs), k, k + 10.0, np.round(np.linspace(-0.2, 0.3, D), 3),
                        np.arange(1, D + 1, dtype=float),
                        [0.2, 0.3, 0.5] if D == 3 else np.full(D, 1.0 / D), 30000.0,
                        300.0, 70.0, "abc123def4567890", ("Hips", "LeftUpLeg", "LeftLeg"),
                        {"Hips": (1.0, 0.0, 0.0, 0.0)})


@dataclass(frozen=True)
class FakeLearn:
    style: PhysicsStyle
    objective_G: float
    converged: bool
    history: tuple
    motion: object
    report: dict


@dataclass(frozen=True)
class FakeSynth:
    motion: object
    converged: bool
    report: dict


def fake_learn(converged=False, forward_converged=True, iterations=3, calls=None):
    """A ``learn_style`` stand-in: G halves per iteration from 1 (iteration 0, the
    starting style), the clip comes back as X_S. ``converged``: G reached its
    tolerance; ``forward_converged``: the forward solve of the learned style did."""
    def learn_style(motion, *, units="auto", up="auto", mass_kg=70.0, max_iter=20,
                    progress=None):
        history = []
        for i in range(iterations + 1):
            record = {"iteration": i, "G": 1.0 / 2 ** i, "step": 0.5 if i else 0.0}
            history.append(record)
            if progress is not None:
                progress(record)
        if calls is not None:
            calls.append({"units": units, "up": up, "mass_kg": mass_kg, "max_iter": max_iter})
        return FakeLearn(toy_style(), history[-1]["G"], converged, tuple(history), motion,
                         {"forward_iterations": 7, "forward_converged": forward_converged})
    return learn_style


def fake_synth(converged=True, calls=None):
    """A ``synthesize`` stand-in: returns ``like`` unchanged and records the edit."""
    def synthesize(style, like, *, edit=None, units="auto", up="auto", max_iter=50):
        if calls is not None:
            calls.append({"style": style, "edit": edit, "units": units, "max_iter": max_iter})
        return FakeSynth(like, converged, {"effort": 12.5, "iterations": 9,
                                           "residuals": {"contact_m": 0.002}})
    return synthesize
