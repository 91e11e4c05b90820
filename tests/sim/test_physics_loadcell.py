"""Net F/T: gain error, low-pass filters, saturation status and the halt on bottoming out."""

from __future__ import annotations

import numpy as np
import pytest

from loadcomp.sim import (
    KGF_N,
    NETFT_FILTER_CUTOFF_HZ,
    STATUS_SATURATED,
    CellModel,
    CellParams,
    case_params,
)
from loadcomp.sim.loadcell import NetFtChannel, filter_alpha

from .conftest import QUIET, quiet


def test_static_gain_error() -> None:
    st = CellModel(CellParams()).static_state(50.0)
    above_kgf = (st.reading_tared_n - st.contact_force_n) / KGF_N
    assert above_kgf == pytest.approx(0.41, abs=0.02)
    # 73.12 kgf true reads 73.53 kgf
    assert 73.12 * (1 + CellParams().ft_gain_error) == pytest.approx(73.53, abs=0.01)


def _run(ch: NetFtChannel, x: np.ndarray) -> np.ndarray:
    ideal = np.zeros((len(x), 6))
    ideal[:, 2] = x
    return ch.process(ideal, np.zeros((len(x), 6)))[2][:, 2]


def test_filter_table_and_none() -> None:
    assert NETFT_FILTER_CUTOFF_HZ[0] is None
    assert [NETFT_FILTER_CUTOFF_HZ[i] for i in range(1, 8)] == [838, 326, 152, 73, 35, 18, 8]
    ch = NetFtChannel(quiet(ft_filter_index=0, ft_gain_error=0.0), 1000.0)
    x = np.r_[np.zeros(10), np.full(10, 100.0)]
    np.testing.assert_array_equal(_run(ch, x), x)


@pytest.mark.parametrize("index", [4, 5, 6, 7])
def test_first_order_lowpass_cutoff(index: int) -> None:
    rate = 7000.0 if index == 4 else 1000.0
    fc = NETFT_FILTER_CUTOFF_HZ[index]
    assert fc is not None
    ch = NetFtChannel(quiet(ft_filter_index=index, ft_gain_error=0.0), rate)
    t = np.arange(int(rate * 4)) / rate
    y = _run(ch, 100.0 * np.sin(2 * np.pi * fc * t))
    amp = np.abs(y[len(y) // 2:]).max()
    assert amp == pytest.approx(100.0 / np.sqrt(2.0), rel=0.03)  # −3 dB at the cutoff
    ch2 = NetFtChannel(quiet(ft_filter_index=index, ft_gain_error=0.0), rate)
    step = _run(ch2, np.r_[0.0, np.full(int(rate), 100.0)])
    tau_samples = np.argmax(step >= 100.0 * (1 - np.exp(-1.0)))
    assert tau_samples == pytest.approx(rate / (2 * np.pi * fc), abs=1.0)
    alpha = filter_alpha(index, rate)
    assert alpha is not None and step[1] == pytest.approx(100.0 * alpha)


def test_filter_state_starts_at_rest_and_spans_blocks() -> None:
    p = CellParams(ft_filter_index=7)
    ch = NetFtChannel(p.model_copy(update=QUIET), 1000.0)
    first = _run(ch, np.full(5, -44.0))
    np.testing.assert_allclose(first, -44.0 * 1.0056)  # no start-up transient
    a, b = (NetFtChannel(p.model_copy(update=QUIET), 1000.0) for _ in range(2))
    x = np.sin(np.arange(300) / 7.0) * 50
    np.testing.assert_array_equal(np.r_[_run(a, x[:100]), _run(a, x[100:])], _run(b, x))


def test_filter_lowers_force_peak() -> None:
    peaks = []
    for idx in (0, 7):
        m = CellModel(case_params("TA22-50mm-120cpm", quiet(ft_filter_index=idx)))
        fa = m.ft_arrays(duration_s=20.0)
        peaks.append(m.ft_newtons(fa.counts)[:, 2].max())
    assert peaks[1] < peaks[0] * 0.985


def test_healthy_status_in_normal_cases(ta22_model: CellModel) -> None:
    assert not ta22_model.ft_arrays().status.any()


def test_bottoming_out_saturates_and_halts(bottoming_model: CellModel) -> None:
    m = bottoming_model
    p = m.params
    assert m.halted_at_s is not None
    fa = m.ft_arrays()
    sat = fa.status == STATUS_SATURATED
    assert sat.any() and set(np.unique(fa.status)) == {0, STATUS_SATURATED}
    assert np.all((fa.status == 0) | (fa.status == STATUS_SATURATED))
    t_sat = fa.t_s[np.argmax(sat)]
    assert m.halted_at_s == pytest.approx(t_sat + p.halt_delay_s, abs=1e-3)
    fz = m.ft_newtons(fa.counts)[:, 2]
    assert np.abs(fz).max() <= p.ft_full_scale_n + 5.0  # gauges clip at full scale
    assert fa.truth.contact_force_n.max() > p.ft_full_scale_n
    status = m.test_status(m.halted_at_s + 0.01)
    assert not status.running and status.finished
    assert status.compressions_done < 12
    assert not m.compressions()[-1].complete
    rest = m.truth(m.timeline_s - 0.1)
    assert rest.z_true_mm == pytest.approx(p.contact_zero_z_mm + p.clearance_mm)
    assert not m.test_status(m.timeline_s - 0.1).running
