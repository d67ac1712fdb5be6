"""Markdown report and plots of a benchmark run; replaces only the "## Peer comparison" section.

:func:`summarise` turns the runs of one (scenario, peer) pair into a :class:`Row` (success over
repeats, median / p95 plan time, medians of the path metrics over the successful runs);
:func:`render_section` writes the tables, the summary ratios, the machine and the versions;
:func:`write_section` splices it into ``docs/benchmarks.md`` between its heading and the next
``## `` heading; :func:`plot_paths` and :func:`plot_time_length` draw the PNGs with opencv.
"""

from __future__ import annotations

import math
import os
import platform
import re
import subprocess
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import cv2
import numpy as np

from .metrics import KAPPA_TOLERANCE, PathMetrics, percentile
from .peers import Run
from .scenarios import Scenario

SECTION = "## Peer comparison"
HEXPATH = "hexpath plan"


@dataclass(frozen=True)
class Row:
    scenario: str
    peer: str
    runs: int
    successes: int  # found, collision-free on re-check
    found: int  # the planner returned a path (before the re-check)
    time_median_s: float
    time_p95_s: float
    length_m: float | None
    max_abs_kappa: float | None
    kappa_ok: bool | None  # every successful run
    cusps: int | None
    min_clearance_m: float | None
    clearance_ok: bool | None  # every successful run keeps footprint - res/sqrt(2)
    headings: bool
    note: str = ""

    @property
    def success_rate(self) -> float:
        return self.successes / self.runs if self.runs else 0.0


def summarise(runs: list[Run], metrics: list[PathMetrics | None], note: str = "") -> Row:
    """One table row from the repeats of one peer on one scenario (metrics[i] of runs[i], None when
    the run found no path). A run succeeds when it found a path that passes the re-check."""
    ok = [m for r, m in zip(runs, metrics) if r.found and m is not None and m.collision_free]
    times = [r.time_s for r in runs]
    med = (lambda xs: float(np.median(xs))) if ok else (lambda xs: None)
    return Row(
        scenario=runs[0].scenario,
        peer=runs[0].peer,
        runs=len(runs),
        successes=len(ok),
        found=sum(r.found for r in runs),
        time_median_s=float(np.median(times)),
        time_p95_s=percentile(times, 95),
        length_m=med([m.length_m for m in ok]),
        max_abs_kappa=float(max(m.max_abs_kappa for m in ok)) if ok else None,
        kappa_ok=all(m.kappa_ok for m in ok) if ok else None,
        cusps=int(max(m.cusps for m in ok)) if ok else None,
        min_clearance_m=float(min(m.min_clearance_m for m in ok)) if ok else None,
        clearance_ok=all(m.clearance_ok for m in ok) if ok else None,
        headings=runs[0].honours_headings,
        note=note,
    )


def _f(v: float | None, fmt: str = ".2f") -> str:
    return "–" if v is None else format(v, fmt)


def _t(v: float) -> str:
    return f"{v * 1000:.1f} ms" if v < 1.0 else f"{v:.2f} s"


def _yn(v: bool | None) -> str:
    return "–" if v is None else ("yes" if v else "**no**")


def scenario_table(sc: Scenario, rows: list[Row], prep: dict[str, float]) -> str:
    k_lim = 1.0 / sc.r_min_m
    h, w = sc.raster.shape
    lines = [
        f"### {sc.name}",
        "",
        f"{sc.description}. Source: {sc.source}; {w} x {h} px at {sc.raster.resolution_m:g} m; "
        f"r_min {sc.r_min_m:g} m (κ limit {k_lim:.3f} 1/m), footprint radius {sc.footprint_m:g} m; "
        f"start ({sc.start[0]:g}, {sc.start[1]:g}, {math.degrees(sc.start[2]):g}°), "
        f"goal ({sc.goal[0]:g}, {sc.goal[1]:g}, {math.degrees(sc.goal[2]):g}°)."
        + (f" hexpath grid inflation (prep, not in plan time): {_t(prep[sc.name])}." if sc.name in prep else ""),
        "",
        "| peer | success | time median | time p95 | length (m) | max abs κ (1/m) | κ ≤ 1/r_min | cusps "
        "| min clearance (m) | headings | note |",
        "| --- | --- | ---: | ---: | ---: | ---: | --- | ---: | ---: | --- | --- |",
    ]
    for r in rows:
        succ = f"{r.successes}/{r.runs}"
        if r.found > r.successes:
            succ += f" ({r.found - r.successes} collide)"
        lines.append(
            f"| {r.peer} | {succ} | {_t(r.time_median_s)} | {_t(r.time_p95_s)} | {_f(r.length_m)} | "
            f"{_f(r.max_abs_kappa, '.3f')} | {_yn(r.kappa_ok)} | {_f(r.cusps, 'd')} | "
            f"{_f(r.min_clearance_m)}{'' if r.clearance_ok is not False else ' **(< footprint)**'} | "
            f"{'yes' if r.headings else 'ignored'} | {r.note} |"
        )
    return "\n".join(lines)


def feasible(r: Row) -> bool:
    """A path a car with r_min could drive: success with curvature within the limit."""
    return r.successes > 0 and bool(r.kappa_ok)


def summary_table(rows: list[Row], scenarios: list[Scenario]) -> str:
    """Per scenario: hexpath's time over each OMPL/pyastar2d peer's time and hexpath's length over
    the best drivable (κ-feasible) peer length."""
    peers = sorted({r.peer for r in rows if r.peer != HEXPATH}, key=lambda p: [r.peer for r in rows].index(p))
    head = "| scenario | hexpath plan | best drivable peer (length) | length ratio | " + " | ".join(
        f"time ÷ {p}" for p in peers
    )
    lines = [head + " |", "| --- | --- | --- | ---: | " + " | ".join("---:" for _ in peers) + " |"]
    for sc in scenarios:
        rs = {r.peer: r for r in rows if r.scenario == sc.name}
        hx = rs.get(HEXPATH)
        drivable = [r for r in rs.values() if r.peer != HEXPATH and feasible(r)]
        best = min(drivable, key=lambda r: r.length_m) if drivable else None
        if hx is None:
            hx_cell = "not run"
        elif feasible(hx):
            hx_cell = f"ok, {hx.length_m:.1f} m, {_t(hx.time_median_s)}"
        else:
            hx_cell = "**failed**" if hx.successes == 0 else "κ over limit"
        ratio = "–"
        if hx is not None and feasible(hx) and best is not None:
            ratio = f"{hx.length_m / best.length_m:.2f}"
        cells = []
        for p in peers:
            r = rs.get(p)
            if hx is None or r is None or not hx.successes or not r.successes or r.time_median_s <= 0:
                cells.append("–")
            else:
                cells.append(f"{hx.time_median_s / r.time_median_s:.3g}")
        best_cell = f"{best.peer} ({best.length_m:.1f} m)" if best else "none"
        lines.append(f"| {sc.name} | {hx_cell} | {best_cell} | {ratio} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def overall_table(rows: list[Row], n_scenarios: int) -> str:
    """Per peer over all scenarios: scenarios solved (at least one repeat succeeded), of them with
    κ within the limit, successful repeats, and the median of its per-scenario median times."""
    peers = list(dict.fromkeys(r.peer for r in rows))
    lines = [
        "| peer | scenarios solved | drivable (κ ≤ 1/r_min) | successful repeats | median plan time |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for p in peers:
        rs = [r for r in rows if r.peer == p]
        solved = sum(r.successes > 0 for r in rs)
        lines.append(
            f"| {p} | {solved}/{n_scenarios} | {sum(feasible(r) for r in rs)}/{n_scenarios} | "
            f"{sum(r.successes for r in rs)}/{sum(r.runs for r in rs)} | "
            f"{_t(float(np.median([r.time_median_s for r in rs])))} |"
        )
    return "\n".join(lines)


def machine_description() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg()) if hasattr(os, "getloadavg") else "n/a"
    mem = ""
    try:
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f", {kb / 1024**2:.1f} GiB RAM"
    except (OSError, ValueError, IndexError):
        pass
    return (
        f"{cpu}, {os.cpu_count()} logical CPUs{mem}; {platform.system()} {platform.release()}; "
        f"Python {platform.python_version()}; load average (1, 5, 15 min) at the end of the run: {load}"
    )


def _hexpath_version() -> str:
    repo = Path(__file__).resolve().parents[2]
    try:
        import tomllib

        ver = tomllib.loads((repo / "pyproject.toml").read_text())["project"]["version"]
    except (OSError, KeyError, ValueError):
        ver = "?"
    try:
        commit = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return f"hexpath {ver}" + (f" (git {commit})" if commit else "")


def package_versions() -> str:
    out = [_hexpath_version()]
    for name in ("numpy", "scipy", "numba", "opencv-python-headless", "ompl", "pyastar2d"):
        try:
            out.append(f"{name} {version(name)}")
        except PackageNotFoundError:
            out.append(f"{name} (not installed)")
    return ", ".join(out)


def render_section(
    *,
    command: str,
    scenarios: list[Scenario],
    skipped: list[str],
    rows: list[Row],
    unavailable: dict[str, str],
    prep: dict[str, float],
    seeds: int,
    images: list[str],
    findings: list[str],
) -> str:
    parts = [
        SECTION,
        "",
        f"Generated by `{command}` (tools/bench; scenarios in tools/bench/scenarios.toml). "
        "Do not edit by hand: the command rewrites this section.",
        "",
        f"- Machine: {machine_description()}. The machine is shared with other jobs, so absolute times are noisy; "
        "ratios measured in the same run are the figures to quote.",
        f"- Versions: {package_versions()}.",
        f"- Every peer runs {seeds} repeat(s) per scenario: OMPL with a new random seed each time, the "
        "deterministic peers (hexpath, pyastar2d) as timing repeats. Time is wall clock around the planner call "
        "only, median and p95 over repeats, after one untimed warm-up call per peer (numba compilation); map "
        "preprocessing (hex inflation and the obstacle distance structure, the allowed raster, pyastar2d's weight "
        "array) is excluded for every peer.",
        "- Success = the planner returned a path and the re-check passed: every point of the path at ≤ half the "
        "map resolution lies on a pixel whose centre is at least the footprint radius from every obstacle pixel "
        "(the same \"centre allowed\" raster the OMPL validity checker and pyastar2d read; the map's outside counts "
        "as obstacle, unknown = obstacle).",
        f"- Metrics (one code path, tools/bench/metrics.py): length and max |κ| (discrete Menger curvature of three "
        f"consecutive samples) over the path resampled at ≤ 0.05 m (exact curve samples for OMPL's Dubins curves and "
        f"hexpath's arcs, vertices kept for polylines); κ ≤ 1/r_min with a relative tolerance of {KAPPA_TOLERANCE:.0%}; "
        "cusps = direction changes > 90° between consecutive segments; min clearance = exact distance to the raw "
        "obstacle pixel squares (the footprint radius is the requirement; marked when below it by more than the "
        "pixel-centre checking slack res/√2). Max |κ|, cusps and clearance are the "
        "worst over successful repeats, length the median.",
        "- \"headings\": whether the peer honours the start and goal yaw (pyastar2d and hexpath's unconstrained "
        "model plan positions only).",
    ]
    parts += [
        "- Peers as configured here: OMPL `DubinsStateSpace(r_min)` (forward only) with `SimpleSetup`, default "
        "planner parameters and optimisation objective (path length), `solve(budget)` then `simplifySolution(0.2 s)`; "
        "RRT* and BIT* are anytime planners and use their whole budget unless BIT* proves its solution optimal (a "
        "direct Dubins curve); RRTConnect stops at its first solution. The validity checker is a Python callable "
        "(nanobind), so every state check crosses into Python: a C++ checker would make OMPL faster, the note column "
        "gives the number of checks. pyastar2d charges the entered pixel's weight per move, diagonals included (a "
        "Chebyshev metric), so its paths zig-zag among equal-cost alternatives and can cut the corner between two "
        "blocked pixels (the re-check reports that as a collision). hexpath uses the c3 model's largest cells, "
        "r_c = r_min / 3.329, on a layout centred on the start; a passage narrower than about two cells plus the "
        "footprint is out of its reach at that cell size (issue 10, finer cells, addresses it).",
    ]
    if skipped:
        parts.append(f"- Skipped (data absent): {', '.join(skipped)}.")
    for peer, why in unavailable.items():
        parts.append(f"- Not run: {peer} — {why}.")
    parts += ["", "### Summary", ""]
    parts += [
        "\"time ÷ peer\" = hexpath plan's median time / that peer's median time, where both succeeded (below 1: "
        "hexpath is faster). Length ratio = hexpath plan's length / the shortest path among the peers that "
        "succeeded with κ ≤ 1/r_min (\"drivable\"); pyastar2d's and the unconstrained model's paths are never "
        "drivable, they are the no-curvature baselines.",
        "",
        summary_table(rows, scenarios),
        "",
        overall_table(rows, len(scenarios)),
        "",
    ]
    if findings:
        parts += ["Where a peer wins, and other findings:", ""] + [f"- {f}" for f in findings] + [""]
    for img in images:
        parts += [f"![{Path(img).stem}]({img})", ""]
    for sc in scenarios:
        parts += [scenario_table(sc, [r for r in rows if r.scenario == sc.name], prep), ""]
    return "\n".join(parts).rstrip() + "\n"


def findings_of(rows: list[Row], scenarios: list[Scenario]) -> list[str]:
    """Plain statements derived from the rows: where peers beat hexpath on time, length or success."""
    out = []
    for sc in scenarios:
        rs = [r for r in rows if r.scenario == sc.name]
        hx = next((r for r in rs if r.peer == HEXPATH), None)
        if hx is None:
            continue
        peers = [r for r in rs if r.peer != HEXPATH]
        if not feasible(hx):
            winners = [r.peer for r in peers if feasible(r)]
            if winners:
                out.append(f"{sc.name}: hexpath plan found no drivable path; {', '.join(winners)} did.")
            continue
        shorter = [r for r in peers if feasible(r) and r.length_m < hx.length_m * 0.99]
        if shorter:
            b = min(shorter, key=lambda r: r.length_m)
            out.append(
                f"{sc.name}: {b.peer} is shorter ({b.length_m:.1f} m vs {hx.length_m:.1f} m, "
                f"{b.length_m / hx.length_m:.2f}x) with κ within the limit."
            )
        faster = [r for r in peers if feasible(r) and r.time_median_s < hx.time_median_s]
        if faster:
            f = min(faster, key=lambda r: r.time_median_s)
            out.append(
                f"{sc.name}: {f.peer} is faster ({_t(f.time_median_s)} vs {_t(hx.time_median_s)}) with a drivable path."
            )
    return out


def write_section(doc: Path, section: str) -> None:
    """Replace the "## Peer comparison" section of ``doc`` (up to the next "## " heading) with
    ``section``, or append it; the rest of the file is kept byte for byte."""
    text = doc.read_text() if doc.exists() else "# Benchmarks\n"
    pattern = re.compile(r"^## Peer comparison[^\n]*\n.*?(?=^## |\Z)", re.S | re.M)
    body = section.rstrip() + "\n\n"
    if pattern.search(text):
        new = pattern.sub(lambda _m: body, text, count=1)
    else:
        new = text.rstrip() + "\n\n" + body
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(new.rstrip() + "\n")


# ---------------------------------------------------------------------------------------------
# plots (opencv)

_COLOURS = [  # BGR, in default_peers order
    (30, 30, 220),  # hexpath plan: red
    (0, 150, 255),  # hexpath unconstrained: orange
    (200, 90, 20),  # pyastar2d: blue
    (230, 200, 80),  # pyastar2d + Chaikin: light blue
    (40, 160, 40),  # RRTConnect 1 s: green
    (160, 50, 140),  # RRT* 1 s: purple
    (40, 90, 140),  # BIT* 1 s: brown
    (20, 190, 190),  # RRTConnect 5 s: olive
    (130, 130, 130),  # RRT* 5 s: grey
    (220, 60, 230),  # BIT* 5 s: magenta
]


def _colour(peers: list[str], peer: str) -> tuple[int, int, int]:
    return _COLOURS[peers.index(peer) % len(_COLOURS)]


def plot_paths(
    path: Path, scenarios: list[Scenario], best_paths: dict[tuple[str, str], np.ndarray], peers: list[str], tile: int = 420
) -> None:
    """One tile per scenario: the map (obstacles black, footprint margin grey) with every peer's
    first successful path in its colour; a legend strip below."""
    tiles = []
    for sc in scenarios:
        raster = sc.raster
        img = np.full((*raster.shape, 3), 255, np.uint8)
        img[~sc.allowed] = (210, 210, 210)
        img[raster.obstacle] = (0, 0, 0)
        img = np.ascontiguousarray(np.flipud(img))
        h, w = raster.shape
        scale = tile / max(h, w)
        img = cv2.resize(img, (max(int(w * scale), 1), max(int(h * scale), 1)), interpolation=cv2.INTER_AREA)
        canvas = np.full((tile, tile, 3), 255, np.uint8)
        canvas[: img.shape[0], : img.shape[1]] = img
        x0, y0 = raster.origin

        def px(xy: np.ndarray) -> np.ndarray:
            u = (xy[:, 0] - x0) / raster.resolution_m * scale
            v = (h - (xy[:, 1] - y0) / raster.resolution_m) * scale
            return np.round(np.stack([u, v], axis=1)).astype(np.int32)

        for peer in peers:
            pts = best_paths.get((sc.name, peer))
            if pts is not None:
                cv2.polylines(canvas, [px(pts)], False, _colour(peers, peer), 2 if peer == HEXPATH else 1, cv2.LINE_AA)
        for pose, col in ((sc.start, (0, 150, 0)), (sc.goal, (200, 0, 0))):
            p = px(np.array([pose[:2]]))[0]
            tip = p + np.round(14 * np.array([math.cos(pose[2]), -math.sin(pose[2])])).astype(np.int32)
            cv2.circle(canvas, tuple(int(v) for v in p), 4, col, -1)
            cv2.arrowedLine(canvas, tuple(int(v) for v in p), tuple(int(v) for v in tip), col, 2, tipLength=0.4)
        (tw, th), _ = cv2.getTextSize(sc.name, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)
        cv2.rectangle(canvas, (2, tile - 14 - th), (10 + tw, tile - 3), (255, 255, 255), -1)
        cv2.putText(canvas, sc.name, (6, tile - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
        cv2.rectangle(canvas, (0, 0), (tile - 1, tile - 1), (120, 120, 120), 1)
        tiles.append(canvas)
    cols = min(len(tiles), 4)
    rows_n = math.ceil(len(tiles) / cols)
    blank = np.full((tile, tile, 3), 255, np.uint8)
    grid_rows = [np.hstack((tiles + [blank] * (rows_n * cols - len(tiles)))[i * cols : (i + 1) * cols]) for i in range(rows_n)]
    sheet = np.vstack(grid_rows)
    legend = np.full((22 * math.ceil(len(peers) / 3) + 8, sheet.shape[1], 3), 255, np.uint8)
    for i, peer in enumerate(peers):
        x, y = 10 + (i % 3) * (sheet.shape[1] // 3), 18 + 22 * (i // 3)
        cv2.line(legend, (x, y - 5), (x + 30, y - 5), _colour(peers, peer), 3)
        cv2.putText(legend, peer, (x + 38, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.vstack([sheet, legend]), [cv2.IMWRITE_PNG_COMPRESSION, 9])


def plot_time_length(path: Path, rows: list[Row], peers: list[str], size: int = 640) -> None:
    """Scatter of median plan time (log x) against length relative to the scenario's shortest
    drivable path, one marker per (scenario, peer) success; hollow markers break the κ limit."""
    pts = []
    for sc_name in sorted({r.scenario for r in rows}):
        rs = [r for r in rows if r.scenario == sc_name and r.successes > 0 and r.length_m]
        ref = min((r.length_m for r in rs if r.kappa_ok), default=None) or min((r.length_m for r in rs), default=None)
        for r in rs:
            pts.append((r.peer, r.time_median_s, r.length_m / ref, bool(r.kappa_ok)))
    img = np.full((size, size + 220, 3), 255, np.uint8)
    m = 60
    if pts:
        tmin = math.floor(math.log10(max(min(p[1] for p in pts), 1e-5)))
        tmax = math.ceil(math.log10(max(p[1] for p in pts)) + 1e-9)
        tmax = max(tmax, tmin + 1)
        lmax = max(1.5, min(max(p[2] for p in pts), 3.0))
        lmin = min(0.95, math.floor(min(p[2] for p in pts) * 20) / 20)

        def to_px(t: float, l: float) -> tuple[int, int]:
            u = m + (math.log10(max(t, 1e-5)) - tmin) / (tmax - tmin) * (size - 2 * m)
            v = size - m - (min(l, lmax) - lmin) / (lmax - lmin) * (size - 2 * m)
            return int(u), int(v)

        for e in range(tmin, tmax + 1):
            u, _ = to_px(10.0**e, 1.0)
            cv2.line(img, (u, m), (u, size - m), (230, 230, 230), 1)
            cv2.putText(img, f"1e{e} s", (u - 18, size - m + 18), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
        step = 0.1 if lmax - lmin <= 1.0 else 0.25
        for l in np.arange(math.ceil(lmin / step) * step, lmax + 1e-9, step):
            _, v = to_px(1.0, l)
            cv2.line(img, (m, v), (size - m, v), (230, 230, 230), 1)
            cv2.putText(img, f"{l:.2f}", (8, v + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
        for peer, t, l, ok in pts:
            cv2.circle(img, to_px(t, l), 5, _colour(peers, peer), -1 if ok else 1, cv2.LINE_AA)
    cv2.putText(img, "median plan time (log)", (size // 2 - 80, size - 15), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
    cv2.putText(img, "length / shortest drivable", (8, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
    cv2.putText(img, "hollow: kappa over 1/r_min", (size - 200, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    for i, peer in enumerate(peers):
        y = m + 22 * i
        cv2.circle(img, (size + 10, y - 4), 5, _colour(peers, peer), -1)
        cv2.putText(img, peer, (size + 22, y), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img, [cv2.IMWRITE_PNG_COMPRESSION, 9])
