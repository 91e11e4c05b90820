"""Physics of the simulated CPR test cell: ABB robot with EGM, test object, tool, ATI load cell.

Conventions: positions mm (z up positive), forces N (compression positive), accelerations mm/s²
(up positive), times s since the sim epoch (t = 0: start of the session; true time, which each
device counts on its own clock).

>>> from loadcomp.sim import CellParams, CellModel
>>> model = CellModel(CellParams())
>>> egm, ft = model.egm_stream(), model.ft_stream()
>>> s, f = egm.next(), ft.next()
"""

from loadcomp.sim.cases import (
    GENERALISATION_SEED,
    case_name,
    case_params,
    generalisation_cases,
    validation_cases,
)
from loadcomp.sim.loadcell import STATUS_ERROR, STATUS_SATURATED, STATUS_SATURATION
from loadcomp.sim.model import BLOCK, CellModel, EgmStream, FtStream
from loadcomp.sim.params import (
    G_M_S2,
    KGF_N,
    NETFT_FILTER_CUTOFF_HZ,
    CellParams,
    ProcedureStep,
    cell_params,
)
from loadcomp.sim.types import (
    CompressionInfo,
    EgmArrays,
    EgmSample,
    FtArrays,
    FtSample,
    RefAccelArrays,
    RefDepthArrays,
    StaticState,
    TestStatus,
    Truth,
    TruthArrays,
)

__all__ = [
    "BLOCK",
    "G_M_S2",
    "KGF_N",
    "NETFT_FILTER_CUTOFF_HZ",
    "STATUS_ERROR",
    "STATUS_SATURATED",
    "STATUS_SATURATION",
    "CellModel",
    "CellParams",
    "CompressionInfo",
    "EgmArrays",
    "EgmSample",
    "EgmStream",
    "FtArrays",
    "FtSample",
    "FtStream",
    "ProcedureStep",
    "RefAccelArrays",
    "RefDepthArrays",
    "StaticState",
    "TestStatus",
    "Truth",
    "TruthArrays",
    "case_name",
    "cell_params",
    "case_params",
    "validation_cases",
    "generalisation_cases",
    "GENERALISATION_SEED",
]
