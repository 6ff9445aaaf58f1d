"""A vessel's response amplitude operators (RAOs) from a user's `raos.csv`: read, validated,
and turned into the ShipMotion FMU's tabulated-RAO parameters for one wave heading.

The file is the table tools such as WAMIT, ShipX or OrcaFlex print: one row per frequency,
degree of freedom and wave heading, with the motion's amplitude per metre of wave amplitude
and its phase. Columns (a header row first; `#` lines are comments; any row order):

- the frequency, one of `frequency_rad_s` (rad/s), `frequency_hz` (Hz) or `period_s` (s);
- `dof`: `roll`, `pitch` or `heave` (any case);
- `heading_deg`: wave heading, DNV convention (180 = head seas, 90 = beam seas from
  starboard, 0 = following seas), in [0, 360);
- the amplitude, one of `amplitude` (SI: rad/m for roll and pitch, m/m for heave) or
  `amplitude_deg_per_m` (deg/m for roll and pitch; heave stays m/m, as the tools print it);
- the phase, one of `phase_deg` or `phase_rad`: the motion's lead on the wave elevation at
  the ship's origin (ShipMotion's convention, fmus/ship_motion/variables.toml: a wave
  eta = a cos(w t + eps) gives the motion amp a cos(w t + eps + phase)). A tool that
  reports phase lags (motion = amp a cos(w t - lag)) needs its sign flipped.

Everything inside is SI (rad/s, rad/m, m/m, rad); degrees appear only where a column's name
says so. Every heading needs roll, pitch and heave at each of the table's frequencies (the
FMU takes one frequency vector), at most MAX_FREQUENCIES of them, at most MAX_HEADINGS
headings. Every problem is found at once and named by file, line and column (`read_raos`
raises RaoError listing them).

The file is untrusted input: it must be a regular file (not a FIFO or a device) of at most
MAX_FILE_BYTES, and it is checked in time linear in its size (each row once; the grid check
runs only once the frequencies and headings are known to be within their limits).

For a heading between the table's headings the RAO is interpolated linearly in heading,
around the circle (the last heading to the first through 360 deg), on the complex
amplitude A e^(i phase), not on amplitude and angle separately (the angle has a branch cut,
and a phase interpolated as an angle across it turns the wrong way). Two neighbouring
headings more than MAX_HEADING_GAP_DEG apart are not interpolated between (a table of 0, 90
and 180 deg says nothing about 270 deg: interpolating 180 -> 360 there would give beam seas
nearly no roll); `heading_problem` says so.
"""

from __future__ import annotations

import csv
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from orchestrator.files import FileRefusedError, decode_text, read_regular_file
from orchestrator.problems import did_you_mean

DEG = math.pi / 180.0
TWO_PI = 2.0 * math.pi

#: the degrees of freedom, in the order of the FMU's rao_amp[d, k] rows (d = 1, 2, 3)
DOFS = ("roll", "pitch", "heave")
#: the FMU's tabulated-RAO slots (rao_omega[1..64])
MAX_FREQUENCIES = 64
#: the most headings a table may hold (one per degree)
MAX_HEADINGS = 360
#: the largest raos.csv read: a full table (360 headings x 3 DOFs x 64 frequencies) is
#: 2.6 MB; our example (scenarios/raos/example_crane_vessel.csv) is 80 KB. A file of this
#: size with every row distinct is refused in about 2 s.
MAX_FILE_BYTES = 4 * 2**20
#: the widest heading gap the table may be interpolated across
MAX_HEADING_GAP_DEG = 90.0
#: problems listed per file before the rest are counted
MAX_LISTED = 20

#: column -> factor to SI, per column group (exactly one column of each group)
FREQUENCY_COLUMNS = ("frequency_rad_s", "frequency_hz", "period_s")
AMPLITUDE_COLUMNS = ("amplitude", "amplitude_deg_per_m")
PHASE_COLUMNS = ("phase_deg", "phase_rad")
COLUMNS = (*FREQUENCY_COLUMNS, "dof", "heading_deg", *AMPLITUDE_COLUMNS, *PHASE_COLUMNS)


class RaoError(ValueError):
    """A raos.csv that cannot be used; `problems` lists every issue, each naming the file."""

    def __init__(self, path: Path, problems: list[str]) -> None:
        self.path = Path(path)
        self.problems = problems
        super().__init__("\n".join(problems))


@dataclass(frozen=True)
class RaoTable:
    """A validated RAO table, SI: `amp[h, d, k]` and `phase[h, d, k]` at heading
    `headings[h]` (rad, ascending in [0, 2 pi)), DOF `DOFS[d]`, frequency `omega[k]`
    (rad/s, ascending); `sha256` is the file's content as read."""

    path: Path
    omega: np.ndarray
    headings: np.ndarray
    amp: np.ndarray
    phase: np.ndarray
    sha256: str

    @property
    def n_frequencies(self) -> int:
        return len(self.omega)

    def heading_problem(self, heading: float) -> str | None:
        """Why the table cannot give RAOs at `heading` (rad, in [0, 2 pi)), or None."""
        a, b, w = self._bracket(heading)
        if a == b and w == 0.0 and self._exact(heading):
            return None
        if len(self.headings) == 1:
            return (
                f"{self.path} has RAOs only at heading {self.headings[0] / DEG:g} deg; "
                f"heading {heading / DEG:g} deg needs RAOs there or at headings around it"
            )
        ha, hb = self.headings[a], self.headings[b]
        gap = (hb - ha) % TWO_PI
        if gap > MAX_HEADING_GAP_DEG * DEG + 1e-12:
            return (
                f"{self.path}: heading {heading / DEG:g} deg lies between the table's headings "
                f"{ha / DEG:g} and {hb / DEG:g} deg, {gap / DEG:g} deg apart; RAOs are "
                f"interpolated across at most {MAX_HEADING_GAP_DEG:g} deg (add RAOs at headings "
                "in between)"
            )
        return None

    def at_heading(self, heading: float) -> tuple[np.ndarray, np.ndarray]:
        """(amp[d, k], phase[d, k]) at `heading` (rad): linear in heading around the circle,
        on the complex amplitude. Call `heading_problem` first (this does not refuse)."""
        a, b, w = self._bracket(heading)
        if a == b:
            return self.amp[a].copy(), self.phase[a].copy()
        za = self.amp[a] * np.exp(1j * self.phase[a])
        zb = self.amp[b] * np.exp(1j * self.phase[b])
        z = (1.0 - w) * za + w * zb
        return np.abs(z), np.angle(z)

    def fmu_parameters(self, heading: float) -> dict[str, float]:
        """ShipMotion's tabulated-RAO parameters at `heading` (rad): rao_n, rao_omega[k],
        rao_amp[d,k] and rao_phase[d,k] for k = 1..rao_n (1-based structured names)."""
        amp, phase = self.at_heading(heading)
        out: dict[str, float] = {"rao_n": self.n_frequencies}
        for k, w in enumerate(self.omega, 1):
            out[f"rao_omega[{k}]"] = float(w)
        for d in range(len(DOFS)):
            for k in range(self.n_frequencies):
                out[f"rao_amp[{d + 1},{k + 1}]"] = float(amp[d, k])
                out[f"rao_phase[{d + 1},{k + 1}]"] = float(phase[d, k])
        return out

    def coverage_problem(self, low: float, high: float, what: str) -> str | None:
        """Why the table's frequencies do not cover [low, high] rad/s (`what` names the
        band, e.g. "the wave components' band"), or None."""
        lo, hi = float(self.omega[0]), float(self.omega[-1])
        need = []
        if lo > low * (1 + 1e-9):
            need.append(f"down to {low:.4g}")
        if hi < high * (1 - 1e-9):
            need.append(f"up to {high:.4g}")
        if not need:
            return None
        return (
            f"{self.path}: its frequencies {lo:.4g}-{hi:.4g} rad/s do not cover {what} "
            f"{low:.4g}-{high:.4g} rad/s (add rows {' and '.join(need)} rad/s)"
        )

    def _exact(self, heading: float) -> bool:
        """`heading` is one of the table's (to 1e-9 rad)."""
        return self._nearest(heading) is not None

    def _nearest(self, heading: float) -> int | None:
        diff = np.abs((self.headings - heading % TWO_PI + math.pi) % TWO_PI - math.pi)
        close = np.nonzero(diff < 1e-9)[0]
        return int(close[0]) if close.size else None

    def _bracket(self, heading: float) -> tuple[int, int, float]:
        """Indices (a, b) of the headings around `heading` and the weight of b; a == b at a
        table heading (and, meaningless, for a one-heading table: see heading_problem)."""
        h = self.headings
        beta = heading % TWO_PI
        exact = self._nearest(heading)
        if exact is not None:
            return exact, exact, 0.0
        b = int(np.searchsorted(h, beta))
        a = b - 1
        if b == len(h):  # past the last heading: towards the first, through 360
            b = 0
        ha, hb = h[a], h[b]  # h[-1] when a == -1: from the last heading, through 0
        span = (hb - ha) % TWO_PI
        w = ((beta - ha) % TWO_PI) / span if span > 0 else 0.0
        return a % len(h), b, float(w)


# ---- reading ---------------------------------------------------------------------------------


def read_raos(path: Path | str) -> RaoTable:
    """Read and validate a raos.csv; raises RaoError listing every problem found."""
    path = Path(path)
    try:
        data = read_regular_file(path, MAX_FILE_BYTES)
        text = decode_text(data, "utf-8-sig")
    except FileRefusedError as exc:
        raise RaoError(path, [f"{path}: {exc}"]) from None
    return parse_raos(text, path, hashlib.sha256(data).hexdigest())


def parse_raos(text: str, path: Path | str, sha256: str = "") -> RaoTable:
    """Validate the text of a raos.csv (see the module docstring); `path` names it. Phases:
    the header, the rows (each checked alone, no repeats), then the grid they must fill
    (every heading and DOF at every frequency)."""
    path = Path(path)
    problems: list[str] = []
    lines = [
        (n, line)
        for n, line in enumerate(text.splitlines(), 1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise RaoError(path, [f"{path}: empty (needs a header row and RAO rows)"])
    header_line, header_text = lines[0]
    header = [c.strip() for c in next(csv.reader([header_text]))]
    columns = _columns(header, path, header_line, problems)
    if columns is None:
        raise RaoError(path, problems)
    if len(lines) == 1:
        raise RaoError(path, [f"{path}: no RAO rows under the header (line {header_line})"])
    values = _rao_rows(lines, header, columns, path, problems)
    if problems:
        raise RaoError(path, _capped(problems, path))
    omegas = sorted({k[0] for k in values})
    headings = sorted({k[2] for k in values})
    _grid_problems(values, omegas, headings, columns["frequency"], path, problems)
    if problems:
        raise RaoError(path, _capped(problems, path))
    shape = (len(headings), len(DOFS), len(omegas))
    amp, phase = np.zeros(shape), np.zeros(shape)
    at_h, at_w = _positions(headings), _positions(omegas)
    for (w, dof, heading), (a, p) in values.items():
        idx = (at_h[heading], DOFS.index(dof), at_w[w])
        amp[idx], phase[idx] = a, p
    return RaoTable(
        path=path,
        omega=np.array(omegas),
        headings=np.array(headings),
        amp=amp,
        phase=np.angle(np.exp(1j * phase)),  # as an angle in [-pi, pi], as interpolated
        sha256=sha256,
    )


def _positions(values: list[float]) -> dict[float, int]:
    return {v: i for i, v in enumerate(values)}


#: a table's row key: (omega rad/s, dof, heading rad)
_Key = tuple[float, str, float]


def _rao_rows(
    lines: list[tuple[int, str]],
    header: list[str],
    columns: dict[str, str],
    path: Path,
    problems: list[str],
) -> dict[_Key, tuple[float, float]]:
    """(amplitude, phase) of every valid row under the header; a repeated key is named."""
    header_line = lines[0][0]
    rows: dict[_Key, int] = {}
    values: dict[_Key, tuple[float, float]] = {}
    for n, line in lines[1:]:
        row = _row(line, header, columns, path, n, problems, header_line)
        if row is None:
            continue
        omega, dof, heading, amp, phase = row
        key = (omega, dof, heading)
        if key in rows:
            problems.append(
                f"{path}:{n}: repeats line {rows[key]} ({dof} at {columns['frequency']} "
                f"{_cell(line, header, columns['frequency'])}, heading {heading / DEG:g} deg)"
            )
            continue
        rows[key] = n
        values[key] = (amp, phase)
    return values


def _grid_problems(
    values: dict[_Key, tuple[float, float]],
    omegas: list[float],
    headings: list[float],
    unit: str,
    path: Path,
    problems: list[str],
) -> None:
    """The rows must fill the grid: 2 to MAX_FREQUENCIES frequencies, at most MAX_HEADINGS
    headings, and a row at each frequency for every heading and DOF (looked for only within
    those limits: at most MAX_HEADINGS x 3 x MAX_FREQUENCIES look-ups)."""
    if len(omegas) > MAX_FREQUENCIES:
        problems.append(
            f"{path}: {len(omegas)} frequencies; ShipMotion takes at most {MAX_FREQUENCIES} "
            "(resample the table)"
        )
    if len(headings) > MAX_HEADINGS:
        problems.append(
            f"{path}: {len(headings)} headings; a table may hold at most {MAX_HEADINGS} "
            "(one per degree)"
        )
    if len(omegas) > MAX_FREQUENCIES or len(headings) > MAX_HEADINGS:
        return
    if len(omegas) < 2:
        problems.append(f"{path}: one frequency; the RAO needs at least 2 to interpolate")
    for heading in headings:
        for dof in DOFS:
            missing = [w for w in omegas if (w, dof, heading) not in values]
            if len(missing) == len(omegas):
                problems.append(
                    f"{path}: heading {heading / DEG:g} deg has no {dof} rows (every heading "
                    "needs roll, pitch and heave)"
                )
            elif missing:
                shown = _show_frequency(missing[0], unit)
                problems.append(
                    f"{path}: heading {heading / DEG:g} deg, {dof}: no row at {unit} {shown}"
                    f"{f' (and {len(missing) - 1} more)' if len(missing) > 1 else ''}; every "
                    f"heading and DOF needs a row at each of the table's {len(omegas)} "
                    "frequencies"
                )


def _columns(
    header: list[str], path: Path, line: int, problems: list[str]
) -> dict[str, str] | None:
    """The header's column of each kind (frequency, amplitude, phase by their unit), or None."""
    where = f"{path}:{line}: header"
    seen: set[str] = set()
    for name in header:
        if name in seen:
            problems.append(f"{where}: column '{name}' appears twice")
        seen.add(name)
        if name not in COLUMNS:
            problems.append(f"{where}: unknown column '{name}'{did_you_mean(name, COLUMNS)}")
    out = {}
    for kind, group in (
        ("frequency", FREQUENCY_COLUMNS),
        ("amplitude", AMPLITUDE_COLUMNS),
        ("phase", PHASE_COLUMNS),
        ("dof", ("dof",)),
        ("heading", ("heading_deg",)),
    ):
        found = [c for c in group if c in seen]
        if len(found) != 1:
            given = f"has {' and '.join(found)}" if found else "has none"
            problems.append(f"{where}: needs exactly one of {', '.join(group)} ({given})")
        else:
            out[kind] = found[0]
    return None if problems else out


def _cell(line: str, header: list[str], column: str) -> str:
    cells = next(csv.reader([line]))
    return cells[header.index(column)].strip()


def _row(
    line: str,
    header: list[str],
    columns: dict[str, str],
    path: Path,
    n: int,
    problems: list[str],
    header_line: int,
) -> tuple[float, str, float, float, float] | None:
    """(omega rad/s, dof, heading rad, amplitude SI, phase rad) of one data line, or None
    (its problems recorded, one per bad cell)."""
    cells = [c.strip() for c in next(csv.reader([line]))]
    if len(cells) != len(header):
        problems.append(
            f"{path}:{n}: {len(cells)} values, but the header (line {header_line}) has "
            f"{len(header)} columns"
        )
        return None
    cell = dict(zip(header, cells, strict=True))
    before = len(problems)

    def number(column: str) -> float:
        text = cell[column]
        try:
            value = float(text)
        except ValueError:
            problems.append(f"{path}:{n}: {column}: must be a number, got {text!r}")
            return math.nan
        if not math.isfinite(value):
            problems.append(f"{path}:{n}: {column}: must be finite, got {text!r}")
        return value

    fcol, acol, pcol = columns["frequency"], columns["amplitude"], columns["phase"]
    f = number(fcol)
    heading_deg = number("heading_deg")
    amp = number(acol)
    phase = number(pcol)
    dof = cell["dof"].lower()
    if dof not in DOFS:
        problems.append(f"{path}:{n}: dof: must be one of {', '.join(DOFS)}, got {cell['dof']!r}")
    if math.isfinite(f) and not f > 0:
        problems.append(f"{path}:{n}: {fcol}: must be > 0, got {cell[fcol]}")
    if math.isfinite(heading_deg) and not 0.0 <= heading_deg < 360.0:
        problems.append(
            f"{path}:{n}: heading_deg: must be in [0, 360) (DNV: 180 head seas, 90 beam seas), "
            f"got {cell['heading_deg']}"
        )
    if math.isfinite(amp) and amp < 0:
        problems.append(
            f"{path}:{n}: {acol}: must be >= 0 (the sign belongs in the phase), got {cell[acol]}"
        )
    if len(problems) > before:
        return None
    omega = {"frequency_rad_s": f, "frequency_hz": TWO_PI * f, "period_s": TWO_PI / f}[fcol]
    if acol == "amplitude_deg_per_m" and dof != "heave":
        amp *= DEG
    return omega, dof, heading_deg * DEG, amp, phase * DEG if pcol == "phase_deg" else phase


def _show_frequency(omega: float, column: str) -> str:
    value = {
        "frequency_rad_s": omega,
        "frequency_hz": omega / TWO_PI,
        "period_s": TWO_PI / omega,
    }[column]
    return f"{value:.6g}"


def _capped(problems: list[str], path: Path) -> list[str]:
    if len(problems) <= MAX_LISTED:
        return problems
    rest = len(problems) - MAX_LISTED
    return [*problems[:MAX_LISTED], f"{path}: ... and {rest} more problems"]
