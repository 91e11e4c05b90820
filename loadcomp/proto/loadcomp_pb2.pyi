from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Pose(_message.Message):
    __slots__ = ("seq", "source_time_ns", "recv_time_ns", "recv_mono_ns", "robot_tm_ms", "x_mm", "y_mm", "z_mm", "qw", "qx", "qy", "qz", "planned_x_mm", "planned_y_mm", "planned_z_mm", "joints_deg", "planned_joints_deg", "gap_before", "stale_before", "motors_on", "rapid_running", "planned_qw", "planned_qx", "planned_qy", "planned_qz", "mci_state", "utilization_pct", "mtype", "move_index", "silent_ns_before", "restart_before")
    SEQ_FIELD_NUMBER: _ClassVar[int]
    SOURCE_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RECV_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RECV_MONO_NS_FIELD_NUMBER: _ClassVar[int]
    ROBOT_TM_MS_FIELD_NUMBER: _ClassVar[int]
    X_MM_FIELD_NUMBER: _ClassVar[int]
    Y_MM_FIELD_NUMBER: _ClassVar[int]
    Z_MM_FIELD_NUMBER: _ClassVar[int]
    QW_FIELD_NUMBER: _ClassVar[int]
    QX_FIELD_NUMBER: _ClassVar[int]
    QY_FIELD_NUMBER: _ClassVar[int]
    QZ_FIELD_NUMBER: _ClassVar[int]
    PLANNED_X_MM_FIELD_NUMBER: _ClassVar[int]
    PLANNED_Y_MM_FIELD_NUMBER: _ClassVar[int]
    PLANNED_Z_MM_FIELD_NUMBER: _ClassVar[int]
    JOINTS_DEG_FIELD_NUMBER: _ClassVar[int]
    PLANNED_JOINTS_DEG_FIELD_NUMBER: _ClassVar[int]
    GAP_BEFORE_FIELD_NUMBER: _ClassVar[int]
    STALE_BEFORE_FIELD_NUMBER: _ClassVar[int]
    MOTORS_ON_FIELD_NUMBER: _ClassVar[int]
    RAPID_RUNNING_FIELD_NUMBER: _ClassVar[int]
    PLANNED_QW_FIELD_NUMBER: _ClassVar[int]
    PLANNED_QX_FIELD_NUMBER: _ClassVar[int]
    PLANNED_QY_FIELD_NUMBER: _ClassVar[int]
    PLANNED_QZ_FIELD_NUMBER: _ClassVar[int]
    MCI_STATE_FIELD_NUMBER: _ClassVar[int]
    UTILIZATION_PCT_FIELD_NUMBER: _ClassVar[int]
    MTYPE_FIELD_NUMBER: _ClassVar[int]
    MOVE_INDEX_FIELD_NUMBER: _ClassVar[int]
    SILENT_NS_BEFORE_FIELD_NUMBER: _ClassVar[int]
    RESTART_BEFORE_FIELD_NUMBER: _ClassVar[int]
    seq: int
    source_time_ns: int
    recv_time_ns: int
    recv_mono_ns: int
    robot_tm_ms: int
    x_mm: float
    y_mm: float
    z_mm: float
    qw: float
    qx: float
    qy: float
    qz: float
    planned_x_mm: float
    planned_y_mm: float
    planned_z_mm: float
    joints_deg: _containers.RepeatedScalarFieldContainer[float]
    planned_joints_deg: _containers.RepeatedScalarFieldContainer[float]
    gap_before: int
    stale_before: bool
    motors_on: bool
    rapid_running: bool
    planned_qw: float
    planned_qx: float
    planned_qy: float
    planned_qz: float
    mci_state: int
    utilization_pct: float
    mtype: int
    move_index: int
    silent_ns_before: int
    restart_before: bool
    def __init__(self, seq: _Optional[int] = ..., source_time_ns: _Optional[int] = ..., recv_time_ns: _Optional[int] = ..., recv_mono_ns: _Optional[int] = ..., robot_tm_ms: _Optional[int] = ..., x_mm: _Optional[float] = ..., y_mm: _Optional[float] = ..., z_mm: _Optional[float] = ..., qw: _Optional[float] = ..., qx: _Optional[float] = ..., qy: _Optional[float] = ..., qz: _Optional[float] = ..., planned_x_mm: _Optional[float] = ..., planned_y_mm: _Optional[float] = ..., planned_z_mm: _Optional[float] = ..., joints_deg: _Optional[_Iterable[float]] = ..., planned_joints_deg: _Optional[_Iterable[float]] = ..., gap_before: _Optional[int] = ..., stale_before: _Optional[bool] = ..., motors_on: _Optional[bool] = ..., rapid_running: _Optional[bool] = ..., planned_qw: _Optional[float] = ..., planned_qx: _Optional[float] = ..., planned_qy: _Optional[float] = ..., planned_qz: _Optional[float] = ..., mci_state: _Optional[int] = ..., utilization_pct: _Optional[float] = ..., mtype: _Optional[int] = ..., move_index: _Optional[int] = ..., silent_ns_before: _Optional[int] = ..., restart_before: _Optional[bool] = ...) -> None: ...

class Wrench(_message.Message):
    __slots__ = ("seq", "source_time_ns", "recv_time_ns", "recv_mono_ns", "ft_sequence", "status", "fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm", "force_n", "saturated", "error", "gap_before", "latched", "stale_before", "session")
    SEQ_FIELD_NUMBER: _ClassVar[int]
    SOURCE_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RECV_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RECV_MONO_NS_FIELD_NUMBER: _ClassVar[int]
    FT_SEQUENCE_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    FX_N_FIELD_NUMBER: _ClassVar[int]
    FY_N_FIELD_NUMBER: _ClassVar[int]
    FZ_N_FIELD_NUMBER: _ClassVar[int]
    TX_NM_FIELD_NUMBER: _ClassVar[int]
    TY_NM_FIELD_NUMBER: _ClassVar[int]
    TZ_NM_FIELD_NUMBER: _ClassVar[int]
    FORCE_N_FIELD_NUMBER: _ClassVar[int]
    SATURATED_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    GAP_BEFORE_FIELD_NUMBER: _ClassVar[int]
    LATCHED_FIELD_NUMBER: _ClassVar[int]
    STALE_BEFORE_FIELD_NUMBER: _ClassVar[int]
    SESSION_FIELD_NUMBER: _ClassVar[int]
    seq: int
    source_time_ns: int
    recv_time_ns: int
    recv_mono_ns: int
    ft_sequence: int
    status: int
    fx_n: float
    fy_n: float
    fz_n: float
    tx_nm: float
    ty_nm: float
    tz_nm: float
    force_n: float
    saturated: bool
    error: bool
    gap_before: int
    latched: bool
    stale_before: bool
    session: int
    def __init__(self, seq: _Optional[int] = ..., source_time_ns: _Optional[int] = ..., recv_time_ns: _Optional[int] = ..., recv_mono_ns: _Optional[int] = ..., ft_sequence: _Optional[int] = ..., status: _Optional[int] = ..., fx_n: _Optional[float] = ..., fy_n: _Optional[float] = ..., fz_n: _Optional[float] = ..., tx_nm: _Optional[float] = ..., ty_nm: _Optional[float] = ..., tz_nm: _Optional[float] = ..., force_n: _Optional[float] = ..., saturated: _Optional[bool] = ..., error: _Optional[bool] = ..., gap_before: _Optional[int] = ..., latched: _Optional[bool] = ..., stale_before: _Optional[bool] = ..., session: _Optional[int] = ...) -> None: ...

class TestState(_message.Message):
    __slots__ = ("seq", "source_time_ns", "recv_time_ns", "running", "depth_mm", "rate_cpm", "count", "step", "run_id", "exec_state", "ctrl_state", "reachable")
    SEQ_FIELD_NUMBER: _ClassVar[int]
    SOURCE_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RECV_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RUNNING_FIELD_NUMBER: _ClassVar[int]
    DEPTH_MM_FIELD_NUMBER: _ClassVar[int]
    RATE_CPM_FIELD_NUMBER: _ClassVar[int]
    COUNT_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    RUN_ID_FIELD_NUMBER: _ClassVar[int]
    EXEC_STATE_FIELD_NUMBER: _ClassVar[int]
    CTRL_STATE_FIELD_NUMBER: _ClassVar[int]
    REACHABLE_FIELD_NUMBER: _ClassVar[int]
    seq: int
    source_time_ns: int
    recv_time_ns: int
    running: bool
    depth_mm: float
    rate_cpm: float
    count: int
    step: int
    run_id: str
    exec_state: str
    ctrl_state: str
    reachable: bool
    def __init__(self, seq: _Optional[int] = ..., source_time_ns: _Optional[int] = ..., recv_time_ns: _Optional[int] = ..., running: _Optional[bool] = ..., depth_mm: _Optional[float] = ..., rate_cpm: _Optional[float] = ..., count: _Optional[int] = ..., step: _Optional[int] = ..., run_id: _Optional[str] = ..., exec_state: _Optional[str] = ..., ctrl_state: _Optional[str] = ..., reachable: _Optional[bool] = ...) -> None: ...

class Estimate(_message.Message):
    __slots__ = ("estimator", "seq", "source_time_ns", "recv_time_ns", "p_mm", "v_mm_s", "a_mm_s2", "delay_s", "causal", "time_ns", "z_corr_mm", "late")
    ESTIMATOR_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
    SOURCE_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RECV_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    P_MM_FIELD_NUMBER: _ClassVar[int]
    V_MM_S_FIELD_NUMBER: _ClassVar[int]
    A_MM_S2_FIELD_NUMBER: _ClassVar[int]
    DELAY_S_FIELD_NUMBER: _ClassVar[int]
    CAUSAL_FIELD_NUMBER: _ClassVar[int]
    TIME_NS_FIELD_NUMBER: _ClassVar[int]
    Z_CORR_MM_FIELD_NUMBER: _ClassVar[int]
    LATE_FIELD_NUMBER: _ClassVar[int]
    estimator: str
    seq: int
    source_time_ns: int
    recv_time_ns: int
    p_mm: float
    v_mm_s: float
    a_mm_s2: float
    delay_s: float
    causal: bool
    time_ns: int
    z_corr_mm: float
    late: bool
    def __init__(self, estimator: _Optional[str] = ..., seq: _Optional[int] = ..., source_time_ns: _Optional[int] = ..., recv_time_ns: _Optional[int] = ..., p_mm: _Optional[float] = ..., v_mm_s: _Optional[float] = ..., a_mm_s2: _Optional[float] = ..., delay_s: _Optional[float] = ..., causal: _Optional[bool] = ..., time_ns: _Optional[int] = ..., z_corr_mm: _Optional[float] = ..., late: _Optional[bool] = ...) -> None: ...

class Force(_message.Message):
    __slots__ = ("estimator", "seq", "source_time_ns", "recv_time_ns", "fz_mes_n", "fz_comp_n", "a_mm_s2", "m_tool_kg", "tared", "late", "time_ns", "fz_cal_n")
    ESTIMATOR_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
    SOURCE_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RECV_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    FZ_MES_N_FIELD_NUMBER: _ClassVar[int]
    FZ_COMP_N_FIELD_NUMBER: _ClassVar[int]
    A_MM_S2_FIELD_NUMBER: _ClassVar[int]
    M_TOOL_KG_FIELD_NUMBER: _ClassVar[int]
    TARED_FIELD_NUMBER: _ClassVar[int]
    LATE_FIELD_NUMBER: _ClassVar[int]
    TIME_NS_FIELD_NUMBER: _ClassVar[int]
    FZ_CAL_N_FIELD_NUMBER: _ClassVar[int]
    estimator: str
    seq: int
    source_time_ns: int
    recv_time_ns: int
    fz_mes_n: float
    fz_comp_n: float
    a_mm_s2: float
    m_tool_kg: float
    tared: bool
    late: bool
    time_ns: int
    fz_cal_n: float
    def __init__(self, estimator: _Optional[str] = ..., seq: _Optional[int] = ..., source_time_ns: _Optional[int] = ..., recv_time_ns: _Optional[int] = ..., fz_mes_n: _Optional[float] = ..., fz_comp_n: _Optional[float] = ..., a_mm_s2: _Optional[float] = ..., m_tool_kg: _Optional[float] = ..., tared: _Optional[bool] = ..., late: _Optional[bool] = ..., time_ns: _Optional[int] = ..., fz_cal_n: _Optional[float] = ...) -> None: ...

class Peak(_message.Message):
    __slots__ = ("estimator", "cycle", "source_time_ns", "recv_time_ns", "raw_peak_force_n", "peak_force_n", "depth_mm", "reference_force_n", "counted", "time_ns", "free_air", "step", "cycle_in_step", "causal", "incomplete", "incomplete_reason", "free_air_corrected_force_n", "free_air_corrected_raw_force_n")
    ESTIMATOR_FIELD_NUMBER: _ClassVar[int]
    CYCLE_FIELD_NUMBER: _ClassVar[int]
    SOURCE_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RECV_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RAW_PEAK_FORCE_N_FIELD_NUMBER: _ClassVar[int]
    PEAK_FORCE_N_FIELD_NUMBER: _ClassVar[int]
    DEPTH_MM_FIELD_NUMBER: _ClassVar[int]
    REFERENCE_FORCE_N_FIELD_NUMBER: _ClassVar[int]
    COUNTED_FIELD_NUMBER: _ClassVar[int]
    TIME_NS_FIELD_NUMBER: _ClassVar[int]
    FREE_AIR_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    CYCLE_IN_STEP_FIELD_NUMBER: _ClassVar[int]
    CAUSAL_FIELD_NUMBER: _ClassVar[int]
    INCOMPLETE_FIELD_NUMBER: _ClassVar[int]
    INCOMPLETE_REASON_FIELD_NUMBER: _ClassVar[int]
    FREE_AIR_CORRECTED_FORCE_N_FIELD_NUMBER: _ClassVar[int]
    FREE_AIR_CORRECTED_RAW_FORCE_N_FIELD_NUMBER: _ClassVar[int]
    estimator: str
    cycle: int
    source_time_ns: int
    recv_time_ns: int
    raw_peak_force_n: float
    peak_force_n: float
    depth_mm: float
    reference_force_n: float
    counted: bool
    time_ns: int
    free_air: bool
    step: int
    cycle_in_step: int
    causal: bool
    incomplete: bool
    incomplete_reason: str
    free_air_corrected_force_n: float
    free_air_corrected_raw_force_n: float
    def __init__(self, estimator: _Optional[str] = ..., cycle: _Optional[int] = ..., source_time_ns: _Optional[int] = ..., recv_time_ns: _Optional[int] = ..., raw_peak_force_n: _Optional[float] = ..., peak_force_n: _Optional[float] = ..., depth_mm: _Optional[float] = ..., reference_force_n: _Optional[float] = ..., counted: _Optional[bool] = ..., time_ns: _Optional[int] = ..., free_air: _Optional[bool] = ..., step: _Optional[int] = ..., cycle_in_step: _Optional[int] = ..., causal: _Optional[bool] = ..., incomplete: _Optional[bool] = ..., incomplete_reason: _Optional[str] = ..., free_air_corrected_force_n: _Optional[float] = ..., free_air_corrected_raw_force_n: _Optional[float] = ...) -> None: ...

class Diag(_message.Message):
    __slots__ = ("service", "seq", "source_time_ns", "recv_time_ns", "state", "received", "published", "rejected", "malformed", "gaps", "duplicates", "reordered", "stale_periods", "dropped", "last_error", "extra")
    class ExtraEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: float
        def __init__(self, key: _Optional[str] = ..., value: _Optional[float] = ...) -> None: ...
    SERVICE_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
    SOURCE_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RECV_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    RECEIVED_FIELD_NUMBER: _ClassVar[int]
    PUBLISHED_FIELD_NUMBER: _ClassVar[int]
    REJECTED_FIELD_NUMBER: _ClassVar[int]
    MALFORMED_FIELD_NUMBER: _ClassVar[int]
    GAPS_FIELD_NUMBER: _ClassVar[int]
    DUPLICATES_FIELD_NUMBER: _ClassVar[int]
    REORDERED_FIELD_NUMBER: _ClassVar[int]
    STALE_PERIODS_FIELD_NUMBER: _ClassVar[int]
    DROPPED_FIELD_NUMBER: _ClassVar[int]
    LAST_ERROR_FIELD_NUMBER: _ClassVar[int]
    EXTRA_FIELD_NUMBER: _ClassVar[int]
    service: str
    seq: int
    source_time_ns: int
    recv_time_ns: int
    state: str
    received: int
    published: int
    rejected: int
    malformed: int
    gaps: int
    duplicates: int
    reordered: int
    stale_periods: int
    dropped: int
    last_error: str
    extra: _containers.ScalarMap[str, float]
    def __init__(self, service: _Optional[str] = ..., seq: _Optional[int] = ..., source_time_ns: _Optional[int] = ..., recv_time_ns: _Optional[int] = ..., state: _Optional[str] = ..., received: _Optional[int] = ..., published: _Optional[int] = ..., rejected: _Optional[int] = ..., malformed: _Optional[int] = ..., gaps: _Optional[int] = ..., duplicates: _Optional[int] = ..., reordered: _Optional[int] = ..., stale_periods: _Optional[int] = ..., dropped: _Optional[int] = ..., last_error: _Optional[str] = ..., extra: _Optional[_Mapping[str, float]] = ...) -> None: ...

class Truth(_message.Message):
    __slots__ = ("seq", "source_time_ns", "recv_time_ns", "z_true_mm", "v_true_mm_s", "a_true_mm_s2", "z_encoder_mm", "contact_force_n", "depth_true_mm")
    SEQ_FIELD_NUMBER: _ClassVar[int]
    SOURCE_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RECV_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    Z_TRUE_MM_FIELD_NUMBER: _ClassVar[int]
    V_TRUE_MM_S_FIELD_NUMBER: _ClassVar[int]
    A_TRUE_MM_S2_FIELD_NUMBER: _ClassVar[int]
    Z_ENCODER_MM_FIELD_NUMBER: _ClassVar[int]
    CONTACT_FORCE_N_FIELD_NUMBER: _ClassVar[int]
    DEPTH_TRUE_MM_FIELD_NUMBER: _ClassVar[int]
    seq: int
    source_time_ns: int
    recv_time_ns: int
    z_true_mm: float
    v_true_mm_s: float
    a_true_mm_s2: float
    z_encoder_mm: float
    contact_force_n: float
    depth_true_mm: float
    def __init__(self, seq: _Optional[int] = ..., source_time_ns: _Optional[int] = ..., recv_time_ns: _Optional[int] = ..., z_true_mm: _Optional[float] = ..., v_true_mm_s: _Optional[float] = ..., a_true_mm_s2: _Optional[float] = ..., z_encoder_mm: _Optional[float] = ..., contact_force_n: _Optional[float] = ..., depth_true_mm: _Optional[float] = ...) -> None: ...

class SimClock(_message.Message):
    __slots__ = ("seq", "source_time_ns", "recv_time_ns", "epoch_ns")
    SEQ_FIELD_NUMBER: _ClassVar[int]
    SOURCE_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RECV_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    EPOCH_NS_FIELD_NUMBER: _ClassVar[int]
    seq: int
    source_time_ns: int
    recv_time_ns: int
    epoch_ns: int
    def __init__(self, seq: _Optional[int] = ..., source_time_ns: _Optional[int] = ..., recv_time_ns: _Optional[int] = ..., epoch_ns: _Optional[int] = ...) -> None: ...

class StreamState(_message.Message):
    __slots__ = ("seq", "source_time_ns", "recv_time_ns", "stream", "stale", "silent_ns", "last_seq", "next_seq", "stale_periods")
    SEQ_FIELD_NUMBER: _ClassVar[int]
    SOURCE_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RECV_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    STREAM_FIELD_NUMBER: _ClassVar[int]
    STALE_FIELD_NUMBER: _ClassVar[int]
    SILENT_NS_FIELD_NUMBER: _ClassVar[int]
    LAST_SEQ_FIELD_NUMBER: _ClassVar[int]
    NEXT_SEQ_FIELD_NUMBER: _ClassVar[int]
    STALE_PERIODS_FIELD_NUMBER: _ClassVar[int]
    seq: int
    source_time_ns: int
    recv_time_ns: int
    stream: str
    stale: bool
    silent_ns: int
    last_seq: int
    next_seq: int
    stale_periods: int
    def __init__(self, seq: _Optional[int] = ..., source_time_ns: _Optional[int] = ..., recv_time_ns: _Optional[int] = ..., stream: _Optional[str] = ..., stale: _Optional[bool] = ..., silent_ns: _Optional[int] = ..., last_seq: _Optional[int] = ..., next_seq: _Optional[int] = ..., stale_periods: _Optional[int] = ...) -> None: ...

class Command(_message.Message):
    __slots__ = ("seq", "source_time_ns", "recv_time_ns", "origin", "text")
    SEQ_FIELD_NUMBER: _ClassVar[int]
    SOURCE_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RECV_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_FIELD_NUMBER: _ClassVar[int]
    TEXT_FIELD_NUMBER: _ClassVar[int]
    seq: int
    source_time_ns: int
    recv_time_ns: int
    origin: str
    text: str
    def __init__(self, seq: _Optional[int] = ..., source_time_ns: _Optional[int] = ..., recv_time_ns: _Optional[int] = ..., origin: _Optional[str] = ..., text: _Optional[str] = ...) -> None: ...

class NetFtConfig(_message.Message):
    __slots__ = ("seq", "source_time_ns", "recv_time_ns", "source", "rdt_rate_hz", "buffer_size", "filter_index", "filter_cutoff_hz", "counts_per_force", "counts_per_torque", "force_unit", "torque_unit", "force_scale_n", "torque_scale_nm", "rating", "limit", "mode", "records_per_datagram", "measured_rate_hz", "rate_mismatch", "product", "serial", "session")
    SEQ_FIELD_NUMBER: _ClassVar[int]
    SOURCE_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RECV_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    SOURCE_FIELD_NUMBER: _ClassVar[int]
    RDT_RATE_HZ_FIELD_NUMBER: _ClassVar[int]
    BUFFER_SIZE_FIELD_NUMBER: _ClassVar[int]
    FILTER_INDEX_FIELD_NUMBER: _ClassVar[int]
    FILTER_CUTOFF_HZ_FIELD_NUMBER: _ClassVar[int]
    COUNTS_PER_FORCE_FIELD_NUMBER: _ClassVar[int]
    COUNTS_PER_TORQUE_FIELD_NUMBER: _ClassVar[int]
    FORCE_UNIT_FIELD_NUMBER: _ClassVar[int]
    TORQUE_UNIT_FIELD_NUMBER: _ClassVar[int]
    FORCE_SCALE_N_FIELD_NUMBER: _ClassVar[int]
    TORQUE_SCALE_NM_FIELD_NUMBER: _ClassVar[int]
    RATING_FIELD_NUMBER: _ClassVar[int]
    LIMIT_FIELD_NUMBER: _ClassVar[int]
    MODE_FIELD_NUMBER: _ClassVar[int]
    RECORDS_PER_DATAGRAM_FIELD_NUMBER: _ClassVar[int]
    MEASURED_RATE_HZ_FIELD_NUMBER: _ClassVar[int]
    RATE_MISMATCH_FIELD_NUMBER: _ClassVar[int]
    PRODUCT_FIELD_NUMBER: _ClassVar[int]
    SERIAL_FIELD_NUMBER: _ClassVar[int]
    SESSION_FIELD_NUMBER: _ClassVar[int]
    seq: int
    source_time_ns: int
    recv_time_ns: int
    source: str
    rdt_rate_hz: int
    buffer_size: int
    filter_index: int
    filter_cutoff_hz: float
    counts_per_force: float
    counts_per_torque: float
    force_unit: str
    torque_unit: str
    force_scale_n: float
    torque_scale_nm: float
    rating: _containers.RepeatedScalarFieldContainer[float]
    limit: _containers.RepeatedScalarFieldContainer[float]
    mode: str
    records_per_datagram: int
    measured_rate_hz: float
    rate_mismatch: bool
    product: str
    serial: str
    session: int
    def __init__(self, seq: _Optional[int] = ..., source_time_ns: _Optional[int] = ..., recv_time_ns: _Optional[int] = ..., source: _Optional[str] = ..., rdt_rate_hz: _Optional[int] = ..., buffer_size: _Optional[int] = ..., filter_index: _Optional[int] = ..., filter_cutoff_hz: _Optional[float] = ..., counts_per_force: _Optional[float] = ..., counts_per_torque: _Optional[float] = ..., force_unit: _Optional[str] = ..., torque_unit: _Optional[str] = ..., force_scale_n: _Optional[float] = ..., torque_scale_nm: _Optional[float] = ..., rating: _Optional[_Iterable[float]] = ..., limit: _Optional[_Iterable[float]] = ..., mode: _Optional[str] = ..., records_per_datagram: _Optional[int] = ..., measured_rate_hz: _Optional[float] = ..., rate_mismatch: _Optional[bool] = ..., product: _Optional[str] = ..., serial: _Optional[str] = ..., session: _Optional[int] = ...) -> None: ...

class RefDepth(_message.Message):
    __slots__ = ("seq", "source_time_ns", "recv_time_ns", "displacement_mm", "head_a_mm", "head_b_mm")
    SEQ_FIELD_NUMBER: _ClassVar[int]
    SOURCE_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RECV_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    DISPLACEMENT_MM_FIELD_NUMBER: _ClassVar[int]
    HEAD_A_MM_FIELD_NUMBER: _ClassVar[int]
    HEAD_B_MM_FIELD_NUMBER: _ClassVar[int]
    seq: int
    source_time_ns: int
    recv_time_ns: int
    displacement_mm: float
    head_a_mm: float
    head_b_mm: float
    def __init__(self, seq: _Optional[int] = ..., source_time_ns: _Optional[int] = ..., recv_time_ns: _Optional[int] = ..., displacement_mm: _Optional[float] = ..., head_a_mm: _Optional[float] = ..., head_b_mm: _Optional[float] = ...) -> None: ...

class RefAccel(_message.Message):
    __slots__ = ("seq", "source_time_ns", "recv_time_ns", "timestamp_ms", "ax_g", "ay_g", "az_g")
    SEQ_FIELD_NUMBER: _ClassVar[int]
    SOURCE_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    RECV_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    TIMESTAMP_MS_FIELD_NUMBER: _ClassVar[int]
    AX_G_FIELD_NUMBER: _ClassVar[int]
    AY_G_FIELD_NUMBER: _ClassVar[int]
    AZ_G_FIELD_NUMBER: _ClassVar[int]
    seq: int
    source_time_ns: int
    recv_time_ns: int
    timestamp_ms: float
    ax_g: float
    ay_g: float
    az_g: float
    def __init__(self, seq: _Optional[int] = ..., source_time_ns: _Optional[int] = ..., recv_time_ns: _Optional[int] = ..., timestamp_ms: _Optional[float] = ..., ax_g: _Optional[float] = ..., ay_g: _Optional[float] = ..., az_g: _Optional[float] = ...) -> None: ...

class WrenchBatch(_message.Message):
    __slots__ = ("wrenches",)
    WRENCHES_FIELD_NUMBER: _ClassVar[int]
    wrenches: _containers.RepeatedCompositeFieldContainer[Wrench]
    def __init__(self, wrenches: _Optional[_Iterable[_Union[Wrench, _Mapping]]] = ...) -> None: ...

class ForceBatch(_message.Message):
    __slots__ = ("forces",)
    FORCES_FIELD_NUMBER: _ClassVar[int]
    forces: _containers.RepeatedCompositeFieldContainer[Force]
    def __init__(self, forces: _Optional[_Iterable[_Union[Force, _Mapping]]] = ...) -> None: ...

class RefDepthBatch(_message.Message):
    __slots__ = ("samples",)
    SAMPLES_FIELD_NUMBER: _ClassVar[int]
    samples: _containers.RepeatedCompositeFieldContainer[RefDepth]
    def __init__(self, samples: _Optional[_Iterable[_Union[RefDepth, _Mapping]]] = ...) -> None: ...

class EstimateBatch(_message.Message):
    __slots__ = ("estimates",)
    ESTIMATES_FIELD_NUMBER: _ClassVar[int]
    estimates: _containers.RepeatedCompositeFieldContainer[Estimate]
    def __init__(self, estimates: _Optional[_Iterable[_Union[Estimate, _Mapping]]] = ...) -> None: ...
