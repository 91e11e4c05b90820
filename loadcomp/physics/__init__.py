"""Physics of the simulated CPR test cell (robot, test object, tool, load cell).

Conventions: positions mm (z up positive), forces N (compression positive), accelerations mm/s²
(up positive), times s since the sim epoch.
"""

from loadcomp.physics.model import CellModel, EgmStream, FtStream
from loadcomp.physics.params import G_M_S2, CellParams, ProcedureStep
from loadcomp.physics.types import EgmSample, FtSample, TestStatus, Truth

__all__ = [
    "G_M_S2",
    "CellModel",
    "CellParams",
    "EgmSample",
    "EgmStream",
    "FtSample",
    "FtStream",
    "ProcedureStep",
    "TestStatus",
    "Truth",
]
