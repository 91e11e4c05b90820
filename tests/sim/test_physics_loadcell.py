"""The Net F/T as it is: its 7 kHz clock, a filter that is not first-order, the gauges'
settling and creep, noise before and after the filter, the event-to-Ethernet latency."""

from __future__ import annotations

import math

import numpy as np
import pytest

from loadcomp.analysis.thesis import step_settling_n
from loadcomp.processing.loadcell import Defilter
from loadcomp.sim import CellModel, CellParams, case_params
from loadcomp.sim.loadcell import FT_CLOCK_HZ, decimation, first_order, stage_alpha

from .conftest import quiet


def _cascade(x: np.ndarray, index: int, stages: int) -> np.ndarray:
    a = stage_alpha(index, stages)
    assert a is not None
    y = x[:, None].copy()
    for _ in range(stages):
        y = first_order(y, a, y[0].copy())
    return np.asarray(y[:, 0])


@pytest.mark.parametrize(("index", "fc"), [(7, 8.0), (5, 35.0), (8, 5.0)])
def test_the_cascade_is_3_db_down_at_the_setting(index: int, fc: float) -> None:
    t = np.arange(0, 4.0, 1.0 / FT_CLOCK_HZ)
    x = np.sin(2 * math.pi * fc * t)
    y = _cascade(x, index, 2)
    amp = np.abs(y[t > 2.0]).max()
    assert amp == pytest.approx(1 / math.sqrt(2), abs=0.01)


def test_a_first_order_inversion_leaves_the_box_filter_in() -> None:
    """The compensator's model (first order at the cutoff) does not undo the box's filter:
    inverting a 2 Hz force through it leaves a residual; a true first-order would be exact."""
    t = np.arange(0, 3.0, 1.0 / FT_CLOCK_HZ)
    x = 700.0 * np.sin(2 * math.pi * 2.0 * t) ** 2
    y = _cascade(x, 7, 2)[::7]  # decimated to 1 kHz as RDT
    seq = np.arange(len(y), dtype=np.int64) * 7  # box ticks: 7 kHz / 7
    back = Defilter(8.0).run(y, seq)
    err = np.abs(back - x[::7])[500:]
    assert err.max() > 5.0  # N: the structure is not what the compensator assumes
    one = _cascade(x, 7, 1)[::7]  # the same cutoff, one stage, at 7 kHz
    assert np.abs(Defilter(8.0).run(one, seq) - x[::7])[500:].max() < err.max()


def test_rdt_rate_and_ft_sequence_come_from_the_box_clock() -> None:
    p = CellParams(ft_clock_error=-0.003)
    m = CellModel(p)
    fa = m.ft_arrays(duration_s=2.0)
    assert decimation(1000.0) == 7
    assert np.all(np.diff(fa.ft_sequence) == 7)
    period = np.diff(fa.t_s).mean()
    assert period == pytest.approx(7 / (FT_CLOCK_HZ * (1 - 0.003)), rel=1e-9)
    np.testing.assert_allclose(fa.t_sent_s - fa.t_s, p.ft_latency_s, atol=1e-12)
    assert decimation(2000.0) == 4  # 7000/n: 1750 Hz, the nearest the box can do


def test_the_reading_settles_below_its_immediate_response() -> None:
    """§6.2.4: after a rapid change against a spring, ≈ 3 N below within seconds."""
    settle, step = step_settling_n(CellParams())
    assert step == pytest.approx(730.0, rel=0.02)
    assert 2.0 < settle < 4.0
    no_gauge = step_settling_n(CellParams(ft_relax_fraction=0.0, ft_creep_fraction=0.0))[0]
    assert no_gauge < settle - 1.5  # most of it is the gauges, the rest the arm settling


def test_static_readings_carry_the_settled_gain() -> None:
    """At rest the gauges have settled: the reading is (1 + gain_error)·F (Table 5.1)."""
    p = case_params("TA22-50mm-100cpm", quiet())
    m = CellModel(p)
    fa = m.ft_arrays(duration_s=2.0)
    fz = m.ft_newtons(fa.counts)[:, 2]
    np.testing.assert_allclose(fz, -1.0056 * p.tool_mass_kg * 9.80665, rtol=1e-6)


def test_noise_after_the_filter_is_white() -> None:
    """With the 5 Hz filter the gauge noise is averaged away; the output stage's is not."""
    base = dict(test_object="free", ft_filter_index=8, ft_noise_n=0.6)
    a = CellModel(CellParams(**base, ft_noise_post_n=0.0)).ft_arrays(duration_s=2.5)
    b = CellModel(CellParams(**base, ft_noise_post_n=0.05)).ft_arrays(duration_s=2.5)
    fa = a.counts[500:, 2] / 1e5
    fb = b.counts[500:, 2] / 1e5
    assert np.std(np.diff(fa)) < 0.01
    assert np.std(np.diff(fb)) == pytest.approx(0.05 * math.sqrt(2), rel=0.15)


def test_saturation_sets_the_status_and_halts_the_test(bottoming_model: CellModel) -> None:
    m = bottoming_model
    assert m.halted_at_s is not None
    fa = m.ft_arrays()
    assert (fa.status != 0).any()
    first = fa.t_s[np.flatnonzero(fa.status)[0]]
    assert m.plan_to_true_s(m.halted_at_s) - first == pytest.approx(
        m.params.halt_delay_s, abs=0.01)
    assert not m.compressions()[-1].complete
