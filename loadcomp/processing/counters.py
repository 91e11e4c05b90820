"""What the node's stages did (:mod:`loadcomp.processing.node`); the services publish it on
their diag topic."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class NodeCounters:
    """What the node did; the services publish these on their diag topic."""

    poses: int = 0
    wrenches: int = 0
    estimates: int = 0
    forces: int = 0
    peaks: int = 0
    late_poses: int = 0
    side_out: int = 0
    """Poses decided while a side stream was out (:mod:`~.sides`): its estimators' late."""
    late_forces: int = 0
    late_states: int = 0


__all__ = ["NodeCounters"]
