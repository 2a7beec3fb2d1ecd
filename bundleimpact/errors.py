"""The exceptions and warnings bundleimpact raises, one family with context."""

from __future__ import annotations

from collections.abc import Iterable


class BundleImpactError(Exception):
    """Base class of every error raised by bundleimpact."""


class UnknownNameError(BundleImpactError, KeyError):
    """A robot, joint or frame name that does not exist; lists the valid ones.

    Attributes:
        kind: What was looked up ("robot", "joint", "frame", ...).
        name: The name that was asked for.
        valid: The names that would have been accepted.
    """

    def __init__(self, kind: str, name: str, valid: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.valid = tuple(valid)
        shown = ", ".join(self.valid) if self.valid else "(none)"
        super().__init__(f"unknown {kind} {name!r}; valid {kind} names: {shown}")

    def __str__(self) -> str:  # KeyError would quote the message otherwise
        return str(self.args[0])


class InvalidInputError(BundleImpactError, ValueError):
    """An argument of the wrong shape, a NaN, or a value out of its range."""


class NotASymmetryError(BundleImpactError):
    """A group that does not leave the Lagrangian invariant.

    Attributes:
        kinetic_residual: Relative size of dM/dq along the generators.
        potential_residual: Relative size of dV/dq along the generators.
    """

    def __init__(self, message: str, kinetic_residual: float, potential_residual: float) -> None:
        self.kinetic_residual = kinetic_residual
        self.potential_residual = potential_residual
        super().__init__(message)


class SingularLockedInertiaError(BundleImpactError):
    """The locked inertia tensor is singular at q: some direction of the group moves no mass there."""


class GuardError(BundleImpactError):
    """A guard that cannot be used at q: vanishing gradient, or q off the surface."""


class NotASymmetryWarning(UserWarning):
    """A group that breaks the potential energy (usually gravity) was accepted."""


class ImpactEnergyWarning(UserWarning):
    """An impact gained kinetic energy on fixed surfaces: Newton's restitution on contacts' normal rows with their
    tangential rows stopped, where the inertia couples the rows (``ImpactEvent.energy_lost`` < 0 marks it)."""


class ModelWarning(UserWarning):
    """A robot model loaded with a quirk: an inertia no rigid body has, locked massless joints, a missing SRDF pose."""
