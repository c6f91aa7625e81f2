"""``study.html``: one self-contained page on a study (images inline, no scripts, offline).

1. the study: machine, sweep, design, variables, how many variants are impossible;
2. for the largest wheel load and for the least allowable total mass: a **tornado**
   (sensitivity) chart — for each variable, the mean over the valid variants at its lowest
   and at its highest value, against the mean over all, variables sorted by their swing
   (largest mean − smallest mean over its values) — and the **main-effect** curves: the
   mean at each value of each variable. A number variable with more than
   :data:`MAX_LEVELS` distinct values (a Latin hypercube) is cut into :data:`BINS` bins of
   equal count, plotted at their mean value. Main effects of a grid are exact; of a
   sample they are estimates;
3. the variants that meet the ``--where`` constraints (all valid variants without any);
4. the impossible variants, by reason.

Matplotlib figures are rendered as PNG and embedded as base64. All text is escaped.

:class:`BackgroundReport` makes the page in a forked child process: started before the
variants are computed, the child imports matplotlib while they are (on the core a study
in this process leaves idle), and draws the page while this process writes the other
files; the same text as :func:`study_html` here.
"""

from __future__ import annotations

import base64
import contextlib
import html
import io
import math
import multiprocessing
import os
from collections import Counter
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from railspectrum._arrow import float64_values, int64_array, valid_values
from railspectrum.render.workers import BackgroundCall
from railspectrum.study.spec import Study
from railspectrum.study.variables import Variable
from railspectrum.study.where import Where

__all__ = ["BINS", "MAX_LEVELS", "BackgroundReport", "Effect", "main_effects", "study_html"]

#: Distinct values of a number variable shown one by one; above, it is binned.
MAX_LEVELS = 12
#: Bins of a number variable with many values.
BINS = 6
#: Rows of the table of variants at most.
MAX_ROWS = 500

#: The results whose sensitivity the page shows: column, words, unit.
TARGETS = (("largest_wheel_load_kN", "largest wheel load", "kN"),
           ("smallest_allowable_mass_kg", "least allowable total mass", "kg"))

_E = html.escape


@dataclass(frozen=True)
class Effect:
    """The main effect of one variable on one result.

    Attributes
    ----------
    variable
        The variable.
    labels
        Each value (or bin) as text.
    x
        Each value (or bin mean) as a number, for number variables (else None).
    means
        The result's mean over the valid variants at each value.
    counts
        How many valid variants each mean is over.
    """

    variable: Variable
    labels: list[str]
    x: list[float] | None
    means: list[float]
    counts: list[int]

    @property
    def swing(self) -> float:
        """Largest mean − smallest mean."""
        return max(self.means) - min(self.means) if self.means else math.nan


def _valid(table: pa.Table, target: str) -> NDArray[np.bool_]:
    y = float64_values(table.column(target))
    ok: NDArray[np.bool_] = np.isfinite(y) & ~valid_values(table.column("error"))
    return ok


def main_effects(study: Study, table: pa.Table, target: str) -> list[Effect]:
    """The main effect of each variable on ``target`` over the valid variants."""
    ok = _valid(table, target)
    y = float64_values(table.column(target))[ok]
    effects = []
    for j, var in enumerate(study.variables):
        values = np.asarray(table.column(var.key).to_pylist(), dtype=object)[ok]
        labels: list[str] = []
        xs: list[float] = []
        means: list[float] = []
        counts: list[int] = []
        if var.kind == "text":
            names = list(study.levels[j]) if study.levels is not None else \
                sorted(set(values.tolist()))
            for level in names:
                sel = values == level
                if sel.any():
                    labels.append(str(level))
                    means.append(float(y[sel].mean()))
                    counts.append(int(sel.sum()))
            effects.append(Effect(var, labels, None, means, counts))
            continue
        numbers = values.astype(float)
        distinct = np.unique(numbers)
        if distinct.size <= MAX_LEVELS:
            for level in distinct:
                sel = numbers == level
                labels.append(f"{level:g}")
                xs.append(float(level))
                means.append(float(y[sel].mean()))
                counts.append(int(sel.sum()))
        else:
            order = np.argsort(numbers, kind="stable")
            for chunk in np.array_split(order, BINS):
                if chunk.size:
                    labels.append(f"{numbers[chunk].min():.4g}–{numbers[chunk].max():.4g}")
                    xs.append(float(numbers[chunk].mean()))
                    means.append(float(y[chunk].mean()))
                    counts.append(int(chunk.size))
        effects.append(Effect(var, labels, xs, means, counts))
    return effects


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _tornado_png(effects: list[Effect], overall: float, words: str, unit: str) -> str:
    from matplotlib import rc_context
    from matplotlib.figure import Figure

    from railspectrum.render.figures import rc_params

    ranked = sorted(effects, key=lambda e: e.swing)
    with rc_context(cast(Any, rc_params())):
        fig = Figure(figsize=(7.0, 1.2 + 0.42 * len(ranked)), layout="constrained")
        ax = fig.subplots()
        for k, e in enumerate(ranked):
            low, high = e.means[0], e.means[-1]
            ax.barh(k, low - overall, left=overall, height=0.6, color="#4477aa",
                    label="at its lowest value" if k == 0 else None)
            ax.barh(k, high - overall, left=overall, height=0.6, color="#ee7733", alpha=0.85,
                    label="at its highest value" if k == 0 else None)
            ax.text(max(low, high, overall), k, f"  swing {e.swing:.4g}", va="center",
                    fontsize=7.5)
        ax.axvline(overall, color="black", linewidth=0.8)
        ax.set_yticks(range(len(ranked)), [e.variable.key for e in ranked])
        ax.set_xlabel(f"mean {words}, {unit} (vertical line: mean over all valid variants)")
        ax.set_title(f"Sensitivity of the {words}")
        ax.legend(loc="lower right", fontsize=7.5)
        ax.margins(x=0.25)
        return _png(fig)


def _effects_png(effects: list[Effect], overall: float, words: str, unit: str) -> str:
    from matplotlib import rc_context
    from matplotlib.figure import Figure

    from railspectrum.render.figures import rc_params

    cols = min(3, len(effects))
    rows = math.ceil(len(effects) / cols)
    with rc_context(cast(Any, rc_params())):
        fig = Figure(figsize=(2.6 * cols + 0.6, 2.3 * rows + 0.4), layout="constrained")
        axes = np.atleast_1d(fig.subplots(rows, cols, sharey=True, squeeze=False)).ravel()
        for ax, e in zip(axes, effects, strict=False):
            x = e.x if e.x is not None else list(range(len(e.means)))
            ax.plot(x, e.means, marker="o", color="#4477aa")
            ax.axhline(overall, color="grey", linewidth=0.7, linestyle="--")
            if e.x is None:
                ax.set_xticks(x, e.labels, rotation=20)
            ax.set_xlabel(e.variable.key)
            ax.grid(alpha=0.3)
        for ax in axes[len(effects):]:
            ax.set_visible(False)
        for ax in axes[::cols]:
            ax.set_ylabel(f"{words}, {unit}")
        fig.suptitle(f"Main effects on the {words} (mean over the valid variants)")
        return _png(fig)


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        if not math.isfinite(value):
            return ""
        return f"{value:.0f}" if abs(value) >= 1000 else f"{value:.4g}"
    return str(value)


def _table(table: pa.Table, columns: list[str], rows: NDArray[np.intp]) -> str:
    head = "".join(f"<th>{_E(c)}</th>" for c in columns)
    data = {c: table.column(c).take(int64_array(rows)).to_pylist()
            for c in columns}
    body = "".join("<tr>" + "".join(f"<td>{_E(_fmt(data[c][i]))}</td>" for c in columns)
                   + "</tr>" for i in range(len(rows)))
    return f'<table class="rows"><tr>{head}</tr>{body}</table>'


def _kv(pairs: list[tuple[str, str]]) -> str:
    return "<table class=\"kv\">" + "".join(
        f"<tr><th>{_E(k)}</th><td>{_E(v)}</td></tr>" for k, v in pairs) + "</table>"


def _sensitivity(study: Study, table: pa.Table) -> str:
    out = []
    for target, words, unit in TARGETS:
        ok = _valid(table, target)
        out.append(f"<h3>{_E(words.capitalize())} ({_E(target)})</h3>")
        if not ok.any():
            out.append("<p>No valid variant has this result.</p>")
            continue
        y = float64_values(table.column(target))[ok]
        overall = float(y.mean())
        effects = main_effects(study, table, target)
        out.append(f"<p>Over {int(ok.sum())} valid variants: mean {overall:.4g} {unit}, "
                   f"from {y.min():.4g} to {y.max():.4g} {unit}.</p>")
        out.append(f'<img src="{_tornado_png(effects, overall, words, unit)}" '
                   f'alt="tornado chart of the {_E(words)}">')
        out.append(f'<img src="{_effects_png(effects, overall, words, unit)}" '
                   f'alt="main effects on the {_E(words)}">')
        rows = "".join(
            f"<tr><td>{_E(e.variable.key)}</td><td>{e.swing:.4g}</td><td>"
            + ", ".join(f"{_E(lab)}: {m:.4g} ({n})" for lab, m, n
                        in zip(e.labels, e.means, e.counts, strict=True)) + "</td></tr>"
            for e in sorted(effects, key=lambda e: -e.swing))
        out.append(f'<table class="rows"><tr><th>variable</th><th>swing, {unit}</th>'
                   f"<th>mean at each value (variants)</th></tr>{rows}</table>")
    return "\n".join(out)


_CSS = """
body { font-family: system-ui, sans-serif; max-width: 72em; margin: 2em auto; padding: 0 1em;
       color: #222; line-height: 1.4; }
h1 { font-size: 1.5em; } h2 { margin-top: 1.8em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
th, td { border: 1px solid #ddd; padding: 0.2em 0.5em; text-align: left; }
table.rows td { text-align: right; font-variant-numeric: tabular-nums; }
table.kv th { background: #f4f4f4; font-weight: normal; }
img { max-width: 100%; display: block; margin: 0.8em 0; }
pre { background: #f6f6f6; padding: 0.6em; overflow-x: auto; font-size: 0.85em; }
.meta { color: #555; }
"""


def study_html(study: Study, table: pa.Table, wheres: tuple[Where, ...],
               selected: np.ndarray[Any, np.dtype[np.bool_]]) -> str:
    """The text of ``study.html`` (see the module)."""
    from railspectrum._version import __version__

    m, s = study.machine, study.settings
    n = table.num_rows
    errors = table.column("error").to_pylist()
    invalid = sum(e is not None for e in errors)
    slews = study.slew_text if s.slew_deg is None else \
        f"{study.slew_text} ({len(s.slew_deg)} angles)"
    design = {"grid": "full factorial (grid)", "lhs": f"Latin hypercube, {study.samples} "
              f"samples, seed {study.seed}", "table": f"table {study.table}"}[study.kind]
    pairs = [("machine", f"{m.name} ({m.source_label}, sha256 {m.sha256[:16]}…)"),
             ("study file", f"{study.label} (sha256 {study.sha256[:16]}…)"),
             ("sweep", f"slew {slews}; {s.per_cylinder} strokes per cylinder "
                       f"({s.per_cylinder ** 3} grid positions); support model {s.support}"
                       + (f"; payload {s.payload_kg:g} kg" if s.payload_kg is not None else "")),
             ("design", design),
             ("variables", "; ".join(
                 f"{v.key}: " + (", ".join(map(_fmt, lv)) if study.levels is not None else
                                 v.kind) for v, lv in zip(
                     study.variables, study.levels or [()] * len(study.variables),
                     strict=True))),
             ("variants", f"{n}, of which {invalid} impossible (recorded with the reason)")]
    sections = [
        f"<h1>Study: {_E(m.name)}</h1>",
        f'<p class="meta">railspectrum {_E(__version__)}. Each variant is the sweep of '
        f"<code>railspectrum run</code> on the machine with the variables' values; its "
        f"results are those of <code>summary.json</code> (<code>study.parquet</code> has "
        f"one row per variant).</p>",
        _kv(pairs),
        "<h2>Sensitivity</h2>",
        "<p>For each variable, the mean of the result over the valid variants at each of its "
        "values (main effect): the tornado chart shows the means at its lowest and highest "
        "value against the mean over all, the variables sorted by their swing (largest "
        "minus smallest mean). "
        + ("A grid's main effects average over every combination of the other variables."
           if study.kind == "grid" else "From a sample, the means are estimates; number "
           f"variables with more than {MAX_LEVELS} values are cut into {BINS} bins of equal "
           "count.") + "</p>",
        _sensitivity(study, table),
    ]
    columns = ["variant", *(v.key for v in study.variables), "largest_wheel_load_kN",
               "largest_wheel_load_support", "largest_wheel_load_slew_deg",
               "smallest_allowable_mass_kg", "largest_allowable_mass_kg"]
    if table.column("permitted_share").null_count < n:
        columns.append("permitted_share")
    rows = np.flatnonzero(selected & np.asarray([e is None for e in errors], dtype=bool))
    if wheres:
        sections.append("<h2>Variants meeting the constraints</h2>")
        sections.append(f"<p>{len(rows)} of {n} variants meet "
                        + " and ".join(f"<code>{_E(str(w))}</code>" for w in wheres) + ".</p>")
    else:
        sections.append("<h2>Variants</h2>")
        sections.append(f"<p>No constraints given (<code>--where</code>): the {len(rows)} "
                        f"valid variants.</p>")
    if len(rows) > MAX_ROWS:
        sections.append(f"<p>The first {MAX_ROWS} are listed; study.parquet has them "
                        f"all.</p>")
    if len(rows):
        sections.append(_table(table, columns, rows[:MAX_ROWS]))
    if invalid:
        sections.append("<h2>Impossible variants</h2>")
        reasons = Counter(e for e in errors if e is not None)
        first: dict[str, int] = {}
        for i, e in enumerate(errors):
            if e is not None:
                first.setdefault(e, i)
        items = "".join(f"<tr><td>{count}</td><td>{first[reason]}</td><td>{_E(reason)}</td>"
                        f"</tr>" for reason, count in reasons.most_common(50))
        sections.append(f'<table class="rows"><tr><th>variants</th><th>first</th>'
                        f"<th>reason</th></tr>{items}</table>")
    sections.append("<h2>The study file</h2>")
    sections.append(f"<pre>{_E(study.text)}</pre>")
    body = "\n".join(sections)
    return (f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
            f"<title>railspectrum study: {_E(m.name)}</title>\n<style>{_CSS}</style>\n"
            f"</head>\n<body>\n{body}\n</body>\n</html>\n")


def _warm_up() -> None:
    """Import what the page's figures need (matplotlib, its Agg renderer, the fonts)."""
    from matplotlib.backends import backend_agg  # noqa: F401
    from matplotlib.figure import Figure  # noqa: F401

    from railspectrum.render.figures import rc_params  # noqa: F401


class BackgroundReport:
    """``study.html`` of a study, made by a forked child process (the module docstring).

    A :class:`railspectrum.render.workers.BackgroundCall` (forked where that is safe; the
    child leaves SIGINT to this process and dies with it) that imports matplotlib, then
    waits for the rows (:meth:`start`); elsewhere, or where the child fails in any way,
    :meth:`html` makes the page here. Use it as a context manager: on leaving, a child
    still running is killed.
    """

    def __init__(self, study: Study, wheres: tuple[Where, ...]) -> None:
        self._study, self._wheres = study, wheres
        self._parent = os.getpid()
        self._rows: tuple[pa.Table, NDArray[np.bool_]] | None = None
        self._receive: Any = None
        self._send: Any = None
        if "fork" in multiprocessing.get_all_start_methods():
            self._receive, self._send = multiprocessing.get_context("fork").Pipe(duplex=False)
        self._call = BackgroundCall(self._page)
        if self._receive is not None:  # the child's end: the child has its own copy
            self._receive.close()
            self._receive = None

    def _page(self) -> str:
        """The page: in the child, of the rows sent to it; here, of those given."""
        if os.getpid() != self._parent:  # the child: its end of the pipe, from the fork
            _warm_up()
            assert self._receive is not None
            table, selected = self._receive.recv()
        else:
            assert self._rows is not None, "start() first"
            table, selected = self._rows
        return study_html(self._study, table, self._wheres, selected)

    def start(self, table: pa.Table, selected: NDArray[np.bool_]) -> None:
        """Give the child the study's rows: it draws the page now."""
        self._rows = (table, selected)
        if self._call.forked and self._send is not None:
            with contextlib.suppress(OSError, ValueError):  # the child is gone
                self._send.send(self._rows)

    def html(self) -> str:
        """The page of the rows given to :meth:`start` (the child's, or made here)."""
        text = self._call.result()
        self.close()
        return str(text)

    def close(self) -> None:
        """Kill the child if it still runs."""
        self._call.close()
        if self._send is not None:
            with contextlib.suppress(OSError):
                self._send.close()
            self._send = None

    def __enter__(self) -> BackgroundReport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
