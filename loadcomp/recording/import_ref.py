"""``loadcomp import-ref FILE --into RUN.mcap``: the interferometer's own recording into a run.

The lab's attocube IDS3010 records on its own (its standalone software, binary ``.aws``), apart
from the cell's PC; exported as text it is read here, aligned to the run's EGM stream and written
as ``ref/depth`` into a **copy** of the run (``RUN.ref.mcap`` unless ``--out``; the input is
never modified), so the reports use the true depth.

**The export** (what this reader accepts): header lines ``Date: …``, ``Channels: n``,
``SampleInterval: µs``, ``SampleCount: N`` (``Key: value``; others kept as text), then an
optional column-title line, then N rows of numbers separated by ``;``, ``,`` or tabs. A leading
time column (title containing "time") is ignored: sample i is at i·SampleInterval of the
instrument's clock. Displacement columns: their unit from the title (``[pm]``, ``[nm]``,
``[um]``/``[µm]``, ``[mm]``; default pm, the IDS's native unit); positive down (towards the
object) as in ``ref/depth`` — a sign the alignment detects and reports. *Unsure*: the real
software's exact titles, separator, decimal mark and whether it writes a time column were not
available to check here (the attocube SDK's ``.aws`` loader returns time, three axes in pm and
error flags; this reader takes the header names of the issue); rows with a decimal comma are
refused with a clear error rather than guessed.

**Alignment**: the export's displacement d (the heads averaged) and the EGM's downward motion
−(z − z₀), both on a 4 ms grid, cross-correlated (normalised, every lag the two spans allow)
→ the instrument's start on the host timeline; refined by a parabola; then d = a + s·(z₀ − z)
fitted by least squares (s: the sign and scale, ≈ ±1; the arm's bending makes the tool
differ from the EGM by up to ≈ 1 mm, so the residual is that plus the alignment's error). The
residual RMS (mm), the lag's difference between the run's two halves (clock rate, but also
the arm's dynamics: ≈ 15 ms on the simulated cell, an indicator only) and the fit are reported
and stored in the copy's metadata ``import_ref``.
"""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from loadcomp.proto import loadcomp_pb2 as pb
from loadcomp.recording.mcapio import RecordingWriter
from loadcomp.recording.stored import Recorded, iter_recorded, read_metadata, topics_of
from loadcomp.runtime.topics import POSE, REF_DEPTH, message_class, relative

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
UNIT_MM = {"pm": 1e-9, "nm": 1e-6, "um": 1e-3, "µm": 1e-3, "mm": 1.0}
REQUIRED = ("Channels", "SampleInterval", "SampleCount")
GRID_NS = 4_000_000


class ImportRefError(ValueError):
    """The export or the recording cannot be used (the message says why)."""


@dataclass(frozen=True)
class IdsExport:
    """An IDS3010 export: header fields, the sample interval (µs), channels in mm."""

    header: dict[str, str]
    interval_us: float
    titles: list[str]
    heads_mm: FloatArray  # n × channels

    @property
    def displacement_mm(self) -> FloatArray:
        return np.asarray(self.heads_mm.mean(axis=1), dtype=np.float64)

    def device_ns(self) -> IntArray:
        return np.rint(np.arange(len(self.heads_mm)) * self.interval_us * 1e3).astype(np.int64)


def _unit(title: str) -> float:
    m = re.search(r"\[\s*([a-zA-Zµ]+)\s*\]", title)
    if m is None:
        return UNIT_MM["pm"]
    u = m.group(1)
    if u not in UNIT_MM:
        raise ImportRefError(f"column {title!r}: unknown unit {u!r}; known: {sorted(UNIT_MM)}")
    return UNIT_MM[u]


def read_ids_export(path: str | Path) -> IdsExport:
    """Parse an export (module docstring); ImportRefError with the line for a bad file."""
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8-sig").splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise ImportRefError(f"{p}: cannot read the export: {err}") from err
    header: dict[str, str] = {}
    i = 0
    while i < len(lines):
        m = re.match(r"^\s*([A-Za-z][A-Za-z ]*):\s*(.*)$", lines[i])
        if m is None:
            break
        header[m.group(1).strip()] = m.group(2).strip()
        i += 1
    missing = [k for k in REQUIRED if k not in header]
    if missing:
        raise ImportRefError(f"{p}: not an IDS3010 export: header field(s) {missing} missing "
                             "(expected Date:, Channels:, SampleInterval: (µs), SampleCount:)")
    try:
        channels = int(header["Channels"])
        interval = float(header["SampleInterval"])
        count = int(header["SampleCount"])
    except ValueError as err:
        raise ImportRefError(f"{p}: bad header value: {err}") from err
    if channels < 1 or not interval > 0 or count < 2:
        raise ImportRefError(f"{p}: Channels {channels}, SampleInterval {interval} µs, "
                             f"SampleCount {count}: nothing to import")
    while i < len(lines) and not lines[i].strip():
        i += 1
    titles: list[str] = []
    sep = ";" if ";" in (lines[i] if i < len(lines) else "") else None
    if i < len(lines) and re.search(r"[A-Za-z]", lines[i]):
        sep = next((s for s in (";", "\t", ",") if s in lines[i]), None)
        titles = ([t.strip() for t in lines[i].split(sep)] if sep is not None
                  else [lines[i].strip()])
        i += 1
    rows = [ln for ln in lines[i:] if ln.strip()]
    if sep is None and rows:
        sep = next((s for s in (";", "\t", ",") if s in rows[0]), None)
    try:
        data = np.array([[float(v) for v in r.split(sep)] for r in rows], dtype=np.float64)
    except ValueError as err:
        raise ImportRefError(f"{p}: a data row is not numbers ({err}); a decimal comma is not "
                             "accepted: export with a decimal point") from err
    if data.ndim != 2 or len(data) != count:
        raise ImportRefError(f"{p}: {len(data)} data rows, the header says SampleCount {count}")
    if not np.isfinite(data).all():
        raise ImportRefError(f"{p}: non-finite values in the data")
    if titles and len(titles) != data.shape[1]:
        raise ImportRefError(f"{p}: {len(titles)} column titles for {data.shape[1]} data columns "
                             "(a decimal comma? export with a decimal point)")
    cols = list(range(data.shape[1]))
    if titles and "time" in titles[0].lower():
        cols = cols[1:]
    elif not titles and data.shape[1] == channels + 1:
        cols = cols[1:]  # an untitled time column
    if len(cols) != channels:
        raise ImportRefError(f"{p}: {len(cols)} displacement columns, the header says "
                             f"Channels {channels}")
    scale = np.array([_unit(titles[c]) if titles else UNIT_MM["pm"] for c in cols])
    return IdsExport(header, interval, [titles[c] for c in cols] if titles else [],
                     data[:, cols] * scale)


@dataclass(frozen=True)
class Alignment:
    """Where the export sits on the run's timeline, and how well it fits the EGM motion."""

    start_ns: int  # host-timeline time of the export's sample 0
    scale: float  # d ≈ offset + scale·(z₀ − z_egm); sign: +1 when the export is positive down
    offset_mm: float
    residual_mm: float
    correlation: float
    drift_ns: int  # lag of the run's second half minus the first's
    samples: int
    notes: dict[str, Any] = field(default_factory=dict)


def _poses(path: Path) -> tuple[IntArray, FloatArray]:
    t, z = [], []
    for r in iter_recorded(path):
        if relative(r.topic) == POSE:
            m = pb.Pose.FromString(r.data)
            t.append(m.recv_time_ns)
            z.append(m.z_mm)
    if len(t) < 500:
        raise ImportRefError(f"{path}: {len(t)} poses: no EGM stream to align to")
    return np.array(t, dtype=np.int64), np.array(z, dtype=np.float64)


def _lag(a: FloatArray, b: FloatArray, near: float | None = None, within: int = 0
         ) -> tuple[float, float]:
    """Shift k (grid steps, sub-step) at which a[k + j] best matches b[j]; its correlation.
    ``near``/``within``: search only there (a periodic motion matches a period off too)."""
    a0, b0 = a - a.mean(), b - b.mean()
    c = signal.correlate(a0, b0, mode="full", method="fft")
    c = c / (np.std(a0) * np.std(b0) * min(len(a), len(b)))
    mag = np.abs(c)
    if near is not None:
        idx = np.arange(len(c)) - (len(b) - 1)
        mag = np.where(np.abs(idx - near) <= within, mag, -1.0)
    i = int(np.argmax(mag))
    best = float(i - (len(b) - 1))
    if 0 < i < len(c) - 1:
        y0, y1, y2 = np.abs(c[i - 1]), np.abs(c[i]), np.abs(c[i + 1])
        den = y0 - 2 * y1 + y2
        if den < 0:
            best += 0.5 * (y0 - y2) / den
    return best, float(c[i])


def align(exp: IdsExport, t_pose: IntArray, z_pose: FloatArray) -> Alignment:
    """Cross-correlate the export with the EGM motion (module docstring)."""
    t0, t1 = int(t_pose[0]), int(t_pose[-1])
    grid = np.arange(t0, t1, GRID_NS)
    down = -(np.interp(grid, t_pose, z_pose) - z_pose[0])
    dev = exp.device_ns()
    dg = np.arange(0, int(dev[-1]), GRID_NS)
    d = np.interp(dg, dev, exp.displacement_mm)
    if len(dg) < 250 or np.std(d) < 1e-3:
        raise ImportRefError("the export holds under 1 s of data or no motion: nothing to align")
    k, corr = _lag(down, d)
    start = t0 + round(k * GRID_NS)
    tt = start + dev
    inside = (tt >= t0) & (tt <= t1)
    if inside.sum() < 250:
        raise ImportRefError("the export and the run barely overlap (best alignment leaves "
                             f"{int(inside.sum())} samples inside the run)")
    zz = np.interp(tt[inside], t_pose, z_pose)
    x = np.column_stack((np.ones(int(inside.sum())), z_pose[0] - zz))
    coef, *_ = np.linalg.lstsq(x, exp.displacement_mm[inside], rcond=None)
    res = exp.displacement_mm[inside] - x @ coef
    h = len(d) // 2
    win = 25  # ±0.1 s: well inside half a compression period
    k1, _ = _lag(down, d[:h], k, win)
    k2, _ = _lag(down, d[h:], k + h, win)
    drift = round((k2 - h - k1) * GRID_NS)
    return Alignment(int(start), float(coef[1]), float(coef[0]), float(np.sqrt(np.mean(res ** 2))),
                     corr, int(drift), int(inside.sum()),
                     {"grid_ms": GRID_NS / 1e6, "lag_halves_grid": [k1, k2 - h]})


def import_ref(export: str | Path, into: str | Path, out: str | Path | None = None, *,
               replace: bool = False) -> tuple[Path, Alignment]:
    """Write a copy of ``into`` with the export as ``ref/depth`` (module docstring)."""
    src = Path(into)
    if not src.exists():
        raise ImportRefError(f"{src}: no such recording")
    dst = Path(out) if out is not None else src.with_suffix(".ref.mcap")
    if dst.resolve() == src.resolve():
        raise ImportRefError("the output must not be the input (the run is never modified)")
    exp = read_ids_export(export)
    topics = topics_of(src)
    cells = {t.split("/", 1)[0] for t in topics if "/" in t}
    has_ref = [t for t in topics if relative(t) == REF_DEPTH]
    if has_ref and not replace:
        raise ImportRefError(f"{src} already has {has_ref[0]}; --replace drops it for the "
                             "import")
    t_p, z_p = _poses(src)
    al = align(exp, t_p, z_p)
    cell = sorted(cells)[0] if cells else "cell1"
    key = f"{cell}/{REF_DEPTH}"
    disp = exp.displacement_mm * (1.0 if al.scale >= 0 else -1.0)  # positive down
    heads = exp.heads_mm * (1.0 if al.scale >= 0 else -1.0)
    t_new = al.start_ns + exp.device_ns()
    src_ns = exp.device_ns()
    msgs: list[Recorded] = []
    for i in range(len(disp)):
        m = pb.RefDepth(seq=i, source_time_ns=int(src_ns[i]), recv_time_ns=int(t_new[i]),
                        displacement_mm=float(disp[i]), head_a_mm=float(heads[i, 0]),
                        head_b_mm=float(heads[i, -1]))
        msgs.append(Recorded(key, int(t_new[i]), m.SerializeToString()))
    meta = read_metadata(src)
    note = {"export": str(export), "header": exp.header, **asdict(al)}
    tmp = dst.with_name(dst.name + ".part")
    with RecordingWriter(tmp) as w:
        for name, data in sorted(meta.items()):
            if name != "import_ref":
                w.metadata(name, data)
        w.metadata("import_ref", {"json": json.dumps(note, sort_keys=True, default=float)})
        j = 0
        for r in iter_recorded(src):
            if relative(r.topic) == REF_DEPTH:
                continue
            while j < len(msgs) and msgs[j].log_time <= r.log_time:
                w.write_raw(key, pb.RefDepth.DESCRIPTOR, msgs[j].data, msgs[j].log_time)
                j += 1
            cls = message_class(r.topic)
            if cls is None:
                raise ImportRefError(f"{src}: topic {r.topic}: unknown message type")
            w.write_raw(r.topic, cls.DESCRIPTOR, r.data, r.log_time)
        for m_ in msgs[j:]:
            w.write_raw(key, pb.RefDepth.DESCRIPTOR, m_.data, m_.log_time)
    tmp.replace(dst)
    return dst, al


def write_ids_export(path: str | Path, interval_us: float, heads_mm: FloatArray, *,
                     date: str = "2026-01-01 00:00:00") -> None:
    """An export in the format :func:`read_ids_export` reads (heads in pm, a time column):
    what the tests make from the simulated cell's interferometer."""
    n, c = heads_mm.shape
    lines = [f"Date: {date}", f"Channels: {c}", f"SampleInterval: {interval_us:g}",
             f"SampleCount: {n}", "",
             "; ".join(["Time [s]"] + [f"Axis {k} [pm]" for k in range(c)])]
    t = np.arange(n) * interval_us * 1e-6
    pm = heads_mm / UNIT_MM["pm"]
    lines += [f"{t[i]:.6f}; " + "; ".join(f"{v:.0f}" for v in pm[i]) for i in range(n)]
    Path(path).write_text("\n".join(lines) + "\n")


__all__ = ["Alignment", "IdsExport", "ImportRefError", "align", "import_ref", "read_ids_export",
           "write_ids_export"]

