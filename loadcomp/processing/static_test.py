"""Static spring-rate test: spring rate with its GUM budget, load-cell gain, robot compliance.

The lab's static test puts a spring on a calibrated scale, jogs the robot to a depth and records,
for each of (typically five) repetitions, the robot's depth, the interferometer's depth, the scale
and the load cell. :func:`load_static_csv` reads such a file, :func:`spring_rate` evaluates it.

Units: depths in mm, masses in kg (the scale and the load cell read kgf; 1 kgf is taken as the
weight of 1 kg, so a reading in kgf is numerically the mass in kg), forces in N, spring rates in
N/mm, ``g`` = 9.81 m/s² (the lab's convention, :data:`G_M_S2`).

Measurement model (GUM, JCGM 100:2008, §4.1)::

    k = m·g / x,   m = m̄ + δm_dev + δm_res,   x = x̄ + δx_dev + δx_res

- ``m̄``, ``x̄``: means of the n repetitions; type A standard uncertainty (GUM §4.2.3)
  ``u(q̄) = s(q)/√n`` with the experimental standard deviation ``s`` (n − 1 in the denominator),
  ν = n − 1 degrees of freedom.
- ``δ…``: corrections with estimate 0 and a type B standard uncertainty from a rectangular
  distribution of half-width ``a`` (GUM §4.3.7): ``u = a/√3``. A resolution ``r`` gives
  ``a = r/2`` (GUM §F.2.2.1). Type B rows whose half-width is 0 are left out of the budget.
- Scale deviation: the certificate gives 0.043 kg at 150 kg. We assume the deviation is
  proportional to the load (a gain error, the usual shape of a scale's error curve from zero):
  ``a = 0.043 kg · m̄ / 150 kg`` (≈ 0.021 kg at 74 kg). This is an interpolation through zero, not
  a certified figure; set ``scale_deviation_at_kg`` to the load itself to use the certificate
  figure unscaled.
- Interferometer deviation: ±1 ppm of the reading, ``a = 1e-6 · x̄``; resolution 0.001 mm.
- Robot depth (``depth="robot"``): resolution 0.01 mm and an optional deviation half-width.

Combined standard uncertainty (law of propagation, GUM §5.1.2, eq. 10)::

    u_c²(k) = Σ cᵢ² u²(xᵢ),   c_m = ∂k/∂m = g/x,   c_x = ∂k/∂x = −m·g/x²

i.e. ``u_c² = (g/x)²·u²(m) + (m·g/x²)²·u²(x)``. The propagation is done by the ``uncertainties``
package (first order, exact derivatives); the budget's sensitivity coefficients are the package's
derivatives. The covariance between ``m̄`` and ``x̄`` (GUM §5.2.2 eq. 13, §5.2.3 eq. 17: they come
from the same repetitions) is neglected in ``u_c(k)``: for a spring the correlation is positive
and ``c_m·c_x < 0``, so the neglected term ``2·c_m·c_x·u(m̄, x̄)`` is negative and neglecting it
is conservative; the sample correlation coefficient is reported as ``r_mass_depth``.

Expanded uncertainty ``U = k_p · u_c`` with the coverage factor ``k_p = 2`` (GUM §6.2, ≈ 95 %
coverage for a normal distribution). The effective degrees of freedom from the Welch–Satterthwaite
formula (GUM §G.4.1, eq. G.2b) ``ν_eff = u_c⁴ / Σ (cᵢ·u(xᵢ))⁴/νᵢ`` (type B: νᵢ = ∞) are reported so
that a reader can judge whether ``k_p = 2`` is adequate.

Secondary figures (for the compensator's calibration and the robot model), propagated with
``uncertainties.correlated_values`` from the full 4×4 covariance matrix of the column means
(``S/n``), because the four readings of one repetition are strongly correlated:

- ``loadcell_gain = mean(loadcell) / mean(scale)`` (dimensionless), plus scale type B. Only the
  ratio is given: all repetitions are at the same load, so a gain + offset fit over the rows would
  be ill-conditioned (the rows span only the repeatability scatter); an offset needs several
  depths. The load cell's own type B is not included: it is the device being calibrated.
- ``depth_deviation_mm = mean(robot) − mean(interferometer)`` (mm), plus both depth type B.
- ``compliance_mm_per_kgf = depth_deviation_mm / mean(scale)`` (mm/kgf).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from uncertainties import correlated_values, ufloat
from uncertainties.core import AffineScalarFunc, Variable

from loadcomp.processing.static_data import (
    COLUMNS,
    COVERAGE_FACTOR,
    DEPTH_SOURCES,
    G_M_S2,
    DepthSource,
    FloatArray,
    Instruments,
    StaticDataError,
    StaticRows,
)

_SQRT3 = math.sqrt(3.0)


@dataclass(frozen=True)
class BudgetRow:
    """One line of the uncertainty budget of k.

    ``sensitivity`` is ∂k/∂Xᵢ in N/mm per ``unit``; ``contribution_n_per_mm`` is
    ``|cᵢ|·u(xᵢ)`` in N/mm; ``dof`` is νᵢ (None for type B, i.e. ∞).
    """

    symbol: str
    quantity: str
    unit: str
    estimate: float
    standard_uncertainty: float
    type: Literal["A", "B"]
    distribution: str
    half_width: float | None
    sensitivity: float
    contribution_n_per_mm: float
    dof: int | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly mapping."""
        return {
            "symbol": self.symbol,
            "quantity": self.quantity,
            "unit": self.unit,
            "estimate": self.estimate,
            "standard_uncertainty": self.standard_uncertainty,
            "type": self.type,
            "distribution": self.distribution,
            "half_width": self.half_width,
            "sensitivity": self.sensitivity,
            "contribution_n_per_mm": self.contribution_n_per_mm,
            "dof": self.dof,
        }


@dataclass(frozen=True)
class SpringRateResult:
    """Outcome of :func:`spring_rate`. Units are in the field names."""

    depth_source: DepthSource
    n: int
    g_m_s2: float
    mass_kg: float
    depth_mm: float
    k_n_per_mm: float
    u_k_n_per_mm: float
    coverage_factor: float
    U95_k_n_per_mm: float
    nu_eff: float
    r_mass_depth: float
    budget: tuple[BudgetRow, ...]
    mean_robot_depth_mm: float
    mean_interferometer_depth_mm: float
    mean_scale_kgf: float
    mean_loadcell_kgf: float
    loadcell_gain: float
    u_loadcell_gain: float
    depth_deviation_mm: float
    u_depth_deviation_mm: float
    compliance_mm_per_kgf: float
    u_compliance_mm_per_kgf: float
    instruments: Instruments

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly mapping (non-finite floats such as ν_eff = ∞ become None)."""

        def fin(v: float) -> float | None:
            return v if math.isfinite(v) else None

        return {
            "depth_source": self.depth_source,
            "n": self.n,
            "g_m_s2": self.g_m_s2,
            "mass_kg": self.mass_kg,
            "depth_mm": self.depth_mm,
            "k_n_per_mm": self.k_n_per_mm,
            "u_k_n_per_mm": self.u_k_n_per_mm,
            "coverage_factor": self.coverage_factor,
            "U95_k_n_per_mm": self.U95_k_n_per_mm,
            "nu_eff": fin(self.nu_eff),
            "r_mass_depth": fin(self.r_mass_depth),
            "mean_robot_depth_mm": self.mean_robot_depth_mm,
            "mean_interferometer_depth_mm": self.mean_interferometer_depth_mm,
            "mean_scale_kgf": self.mean_scale_kgf,
            "mean_loadcell_kgf": self.mean_loadcell_kgf,
            "loadcell_gain": self.loadcell_gain,
            "u_loadcell_gain": self.u_loadcell_gain,
            "depth_deviation_mm": self.depth_deviation_mm,
            "u_depth_deviation_mm": self.u_depth_deviation_mm,
            "compliance_mm_per_kgf": self.compliance_mm_per_kgf,
            "u_compliance_mm_per_kgf": self.u_compliance_mm_per_kgf,
            "instruments": self.instruments.model_dump(),
            "budget": [row.to_dict() for row in self.budget],
        }


# --------------------------------------------------------------------------------------------
# CSV


def _type_a(values: FloatArray) -> tuple[float, float]:
    """Mean and standard deviation of the mean ``s/√n`` (GUM §4.2.3), same unit as values."""
    n = len(values)
    return float(np.mean(values)), float(np.std(values, ddof=1)) / math.sqrt(n)


def _uvar(value: float, std: float, tag: str) -> Variable | float:
    """A ufloat, or a plain float when std is 0 (the package warns about std 0)."""
    return ufloat(value, std, tag) if std > 0 else value


def _std(q: AffineScalarFunc | float) -> float:
    return float(q.std_dev) if isinstance(q, AffineScalarFunc) else 0.0


def _nominal(q: AffineScalarFunc | float) -> float:
    return float(q.nominal_value) if isinstance(q, AffineScalarFunc) else float(q)


@dataclass(frozen=True)
class _Input:
    symbol: str
    quantity: str
    unit: str
    estimate: float
    std: float
    type: Literal["A", "B"]
    half_width: float | None
    dof: int | None

    @property
    def distribution(self) -> str:
        if self.type == "A":
            return "normal"
        return "rectangular"


def _rect(symbol: str, quantity: str, unit: str, half_width: float) -> _Input:
    return _Input(symbol, quantity, unit, 0.0, half_width / _SQRT3, "B", half_width, None)


def _depth_inputs(
    rows: StaticRows, source: DepthSource, inst: Instruments
) -> tuple[float, list[_Input]]:
    """Mean depth and the budget inputs of the depth from ``source``."""
    if source == "interferometer":
        mean, u_a = _type_a(rows.interferometer_depth_mm)
        label = "interferometer"
        b = [
            _rect(
                "δx_dev",
                f"interferometer deviation, {inst.interferometer_deviation_ppm:g} ppm",
                "mm",
                inst.interferometer_deviation_ppm * 1e-6 * mean,
            ),
            _rect(
                "δx_res",
                "interferometer resolution",
                "mm",
                inst.interferometer_resolution_mm / 2,
            ),
        ]
    else:
        mean, u_a = _type_a(rows.robot_depth_mm)
        label = "robot"
        b = [
            _rect(
                "δx_dev",
                "robot depth deviation",
                "mm",
                inst.robot_deviation_mm,
            ),
            _rect(
                "δx_res",
                "robot depth resolution",
                "mm",
                inst.robot_resolution_mm / 2,
            ),
        ]
    a = _Input("x̄", f"depth ({label}), repeat.", "mm", mean, u_a, "A", None, rows.n - 1)
    return mean, [a, *b]


def _scale_inputs(mean_kg: float, u_a: float, n: int, inst: Instruments) -> list[_Input]:
    return [
        _Input("m̄", "mass (scale), repeat.", "kg", mean_kg, u_a, "A", None, n - 1),
        _rect(
            "δm_dev",
            "scale deviation (∝ load)",
            "kg",
            inst.scale_deviation_half_width_kg(mean_kg),
        ),
        _rect(
            "δm_res",
            "scale resolution",
            "kg",
            inst.scale_resolution_kg / 2,
        ),
    ]


def _sum_of(inputs: list[_Input], tag_prefix: str) -> tuple[Any, dict[str, Any]]:
    """``Σ (estimate ± u)`` over the inputs, and each input's ufloat (or float) by symbol."""
    parts = {
        i.symbol: _uvar(i.estimate, i.std, f"{tag_prefix}{i.symbol}")
        for i in inputs
        if i.type == "A" or (i.half_width or 0.0) > 0
    }
    return sum(parts.values()), parts


def spring_rate(
    rows: StaticRows,
    depth: DepthSource = "interferometer",
    instruments: Instruments | None = None,
    g_m_s2: float = G_M_S2,
) -> SpringRateResult:
    """Spring rate k = m̄·g/x̄ (N/mm) with its GUM budget, plus gain, deviation and compliance.

    ``depth`` selects the depth used for k: the interferometer (reference) or the robot's own
    depth; the latter includes the robot's compliance (≈ 0.86 mm at 74 kgf on TA22), so it
    under-estimates k by ≈ 1.7 % and is meant for comparison only. See the module docstring for
    the model, the type A/B contributions and the propagation.
    """
    if depth not in DEPTH_SOURCES:
        raise ValueError(f"depth must be one of {DEPTH_SOURCES}, got {depth!r}")
    if rows.n < 2:
        raise StaticDataError(f"{rows.n} repetition(s); at least 2 are needed")
    for name in ("robot_depth_mm", "interferometer_depth_mm", "scale_kgf"):
        if np.any(rows.column(name) <= 0):
            raise StaticDataError(f"{name} must be > 0 in every repetition")
    inst = instruments if instruments is not None else Instruments()
    n = rows.n

    # --- k and its budget --------------------------------------------------------------------
    m_mean, m_ua = _type_a(rows.scale_kgf)
    m_inputs = _scale_inputs(m_mean, m_ua, n, inst)
    x_mean, x_inputs = _depth_inputs(rows, depth, inst)
    m, m_parts = _sum_of(m_inputs, "k:")
    x, x_parts = _sum_of(x_inputs, "k:")
    k = m * g_m_s2 / x
    c_m = g_m_s2 / x_mean  # ∂k/∂m, N/mm per kg
    c_x = -m_mean * g_m_s2 / x_mean**2  # ∂k/∂x, N/mm per mm
    derivs = k.derivatives if isinstance(k, AffineScalarFunc) else {}

    budget: list[BudgetRow] = []
    for inputs, parts, c_default in ((m_inputs, m_parts, c_m), (x_inputs, x_parts, c_x)):
        for inp in inputs:
            if inp.symbol not in parts:
                continue
            var = parts[inp.symbol]
            c = float(derivs.get(var, c_default)) if isinstance(var, Variable) else c_default
            budget.append(
                BudgetRow(
                    symbol=inp.symbol,
                    quantity=inp.quantity,
                    unit=inp.unit,
                    estimate=inp.estimate,
                    standard_uncertainty=inp.std,
                    type=inp.type,
                    distribution=inp.distribution,
                    half_width=inp.half_width,
                    sensitivity=c,
                    contribution_n_per_mm=abs(c) * inp.std,
                    dof=inp.dof,
                )
            )
    u_k = _std(k)
    nu_den = sum(r.contribution_n_per_mm**4 / r.dof for r in budget if r.dof)
    nu_eff = u_k**4 / nu_den if nu_den > 0 else math.inf
    x_sel = rows.interferometer_depth_mm if depth == "interferometer" else rows.robot_depth_mm
    if np.std(x_sel) > 0 and np.std(rows.scale_kgf) > 0:
        r_mx = float(np.corrcoef(rows.scale_kgf, x_sel)[0, 1])
    else:
        r_mx = math.nan

    # --- secondary figures, correlated type A over the four columns ------------------------
    data = np.vstack([rows.column(c) for c in COLUMNS])  # 4 × n
    means = data.mean(axis=1)
    cov_means = np.atleast_2d(np.cov(data, ddof=1)) / n
    if np.any(np.diag(cov_means) > 0):
        robot_u, interf_u, scale_u, lc_u = correlated_values(
            means.tolist(), cov_means, tags=[f"A:{c}" for c in COLUMNS]
        )
    else:
        robot_u, interf_u, scale_u, lc_u = (float(v) for v in means)
    # share the very same type B variables with k (so k and these figures stay consistent)
    scale_b = {s: v for s, v in m_parts.items() if s != "m̄"}
    selected_b = {s: v for s, v in x_parts.items() if s != "x̄"}
    other: DepthSource = "robot" if depth == "interferometer" else "interferometer"
    _, other_b = _sum_of(_depth_inputs(rows, other, inst)[1][1:], f"B:{other}:")
    interf_b, robot_b = (
        (selected_b, other_b) if depth == "interferometer" else (other_b, selected_b)
    )
    scale_tot = scale_u + sum(scale_b.values())
    interf_tot = interf_u + sum(interf_b.values())
    robot_tot = robot_u + sum(robot_b.values())
    gain = lc_u / scale_tot
    deviation = robot_tot - interf_tot
    compliance = deviation / scale_tot

    return SpringRateResult(
        depth_source=depth,
        n=n,
        g_m_s2=g_m_s2,
        mass_kg=m_mean,
        depth_mm=x_mean,
        k_n_per_mm=_nominal(k),
        u_k_n_per_mm=u_k,
        coverage_factor=COVERAGE_FACTOR,
        U95_k_n_per_mm=COVERAGE_FACTOR * u_k,
        nu_eff=nu_eff,
        r_mass_depth=r_mx,
        budget=tuple(budget),
        mean_robot_depth_mm=float(means[0]),
        mean_interferometer_depth_mm=float(means[1]),
        mean_scale_kgf=float(means[2]),
        mean_loadcell_kgf=float(means[3]),
        loadcell_gain=_nominal(gain),
        u_loadcell_gain=_std(gain),
        depth_deviation_mm=_nominal(deviation),
        u_depth_deviation_mm=_std(deviation),
        compliance_mm_per_kgf=_nominal(compliance),
        u_compliance_mm_per_kgf=_std(compliance),
        instruments=inst,
    )
