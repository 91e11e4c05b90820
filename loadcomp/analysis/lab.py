"""The lab's static tests on the simulated cell: what its instruments would read.

The robot held at a depth on a spring (jogged until the interferometer reads the target), five
or three repetitions with each instrument's resolution and repeatability: the robot's encoder
depth (0.01 mm), the interferometer (0.001 mm, σ 2 µm), the scale (0.01 kgf, σ 0.1 N) and the
load cell (0.001 kgf). :func:`static_calibration` evaluates them as the lab does
(:func:`loadcomp.processing.static_test.spring_rate`) into the load-cell gain, the linear
compliance C of the 50 mm test and the deflection table δ(F) from tests at 5…85 mm.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from loadcomp.processing.compliance import Compliance
from loadcomp.sim import CellModel, CellParams


@dataclass(frozen=True)
class StaticCalibration:
    """What the static tests gave: gain (reading/scale), linear C, deflection table."""

    gain: float
    u_gain: float
    compliance_mm_per_kgf: float
    table: tuple[tuple[float, float], ...]

    def compliance(self) -> Compliance:
        return Compliance.from_table(self.table)


def static_rows(model: CellModel, true_depth_mm: float, reps: int, rng: np.random.Generator,
                 tare_at_zero: bool = False
                 ) -> tuple[list[float], list[float], list[float], list[float]]:
    """``tare_at_zero``: scale and load cell zeroed at the contact zero point (preload on), as
    the lab does for the spring rate (rate × depth excludes the preload)."""
    enc = true_depth_mm
    for _ in range(6):  # jog until the interferometer reads the target depth
        st = model.static_state(enc)
        enc += true_depth_mm - st.true_depth_mm
    st = model.static_state(enc)
    if tare_at_zero:
        z = model.static_state(0.0)
        st = replace(st, contact_force_n=st.contact_force_n - z.contact_force_n,
                     reading_tared_n=st.reading_tared_n - z.reading_tared_n)
    g = 9.81  # the lab's convention (loadcomp.processing.static_test)
    rob, itf, scl, lcl = [], [], [], []
    for _ in range(reps):
        dn = rng.normal(0.0, 0.002)
        fn = rng.normal(0.0, 0.1)
        rob.append(round(st.encoder_depth_mm + rng.normal(0.0, 0.004), 2))
        itf.append(round(st.true_depth_mm + dn, 3))
        scl.append(round((st.contact_force_n + fn) / g, 2))
        lcl.append(round((st.reading_tared_n + fn * st.reading_tared_n / st.contact_force_n)
                         / g + rng.normal(0.0, 0.004), 3))
    return rob, itf, scl, lcl


def static_calibration(sim: CellParams, seed: int = 7) -> StaticCalibration:
    """The lab's static tests on the simulated cell (module docstring, step 1)."""
    from loadcomp.processing.static_test import StaticRows, spring_rate

    params = CellParams.model_validate({**sim.model_dump(), "test_object": "TA22"})
    model = CellModel(params)
    rng = np.random.default_rng(seed)
    res = spring_rate(StaticRows.from_sequences(*static_rows(model, 50.0, 5, rng),
                                                source="simulated static test, TA22 50 mm"))
    table = []
    for depth in range(5, 90, 5):
        rob, itf, scl, _ = static_rows(model, float(depth), 3, rng)
        f_n = float(np.mean(scl)) * 9.81
        table.append((f_n, float(np.mean(rob) - np.mean(itf))))
    return StaticCalibration(res.loadcell_gain, res.u_loadcell_gain,
                             res.compliance_mm_per_kgf, tuple(table))




__all__ = ["StaticCalibration", "static_calibration", "static_rows"]
