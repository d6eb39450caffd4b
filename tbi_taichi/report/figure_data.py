"""What each figure of the report shows, as data series (``figures.py`` draws them).

- maxima against speed for every clause that has a value, with its limit at each speed;
- histories of the governing case (deck mid-span of the governing span, the kept wheelset of the largest force,
  the governing car where its history was kept, else the kept car of the largest peak, each
  caption saying which and why: the paper's Figs. 9-12);
- exceedance curves over the irregularity samples at the governing speed, with the Gumbel fit
  (samples > 1);
- the exceedance probability against speed with its interval, and its convergence as samples
  are added (samples > 1, from the results' ``exceedance_*`` variables).

Values per speed and per sample are the verdicts of the same clauses evaluated on that part
of the results (``checks.evaluate`` on ``ds.isel(speed=[i])``): the same filters, units and
limits as the verdict table, so that the figure's worst point is the table's value.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import xarray as xr

from ..checks.evaluate import ADVISORY_STATUS
from .context import Figure, FigureTable, Series, format_number

# History figures: (variable, what it is, display unit, factor, clause quantities that govern).
HISTORIES = (
    ("deck_disp_z", "Deck vertical displacement", "mm", 1e3, ("deck_disp_z",)),
    ("deck_acc_z", "Deck vertical acceleration", "m/s²", 1.0, ("deck_acc_z",)),
    ("wheel_force_z", "Vertical wheel/rail force P", "kN", 1e-3,
     ("wheel_unloading_rate", "wheel_force_z", "derailment_coefficient")),
    ("carbody_acc_z", "Car-body vertical acceleration", "m/s²", 1.0, ("carbody_acc_z", "sperling_z")),
    # lateral: only where the vehicle model wrote them (3D)
    ("deck_disp_y", "Deck lateral displacement", "mm", 1e3, ("deck_disp_y",)),
    ("deck_acc_y", "Deck lateral acceleration", "m/s²", 1.0, ("deck_acc_y",)),
    ("wheel_force_y", "Lateral wheel/rail force Q", "kN", 1e-3, ("derailment_coefficient", "wheelset_lateral_force")),
    ("carbody_acc_y", "Car-body lateral acceleration", "m/s²", 1.0, ("carbody_acc_y", "sperling_y")),
    # the excitation beside the response: an earthquake's ground motion in the governing
    # running-safety case (the wheel force figures' case)
    ("ground_acc", "Ground acceleration", "m/s²", 1.0,
     ("wheel_unloading_rate", "wheel_force_z", "derailment_coefficient")),
    # the excitation beside the response: only where the run had [wind]
    ("wind_speed", "Wind speed at deck level", "m/s", 1.0, ()),
)


def _instance_coords(g: dict) -> dict:
    """A verdict's governing case in the Dataset's dimension names (``speed_kmh`` → ``speed``)."""
    out = dict(g)
    if "speed_kmh" in out:
        out["speed"] = out.pop("speed_kmh")
    return out


def _display(unit: str) -> tuple[str, float]:
    """The report's unit of a code's quantity and the factor to it (the verdict table's)."""
    from .units import display_unit

    shown, factor = display_unit(unit)
    return shown or "–", factor


def _key(v: Any, position: int) -> tuple[str, str]:
    return (v.code, v.check_id or str(position))


def _keyed(verdicts: Sequence[Any]) -> dict[tuple[str, str], Any]:
    out: dict[tuple[str, str], Any] = {}
    position: dict[str, int] = {}
    for v in verdicts:
        i = position.get(v.code, 0)
        position[v.code] = i + 1
        out[_key(v, i)] = v
    return out


class _PartVerdicts:
    """Verdicts of the same codes on parts of the results, evaluated once each.

    ``keys``: the clauses the figures read (``None``: every clause); only those are evaluated on
    a part, each as ``evaluate`` evaluates it (clauses are evaluated one by one, on nothing but
    the results, the code file and the inputs). :meth:`prefetch` evaluates many parts at once,
    half of them in a second process where a core is free.

    Every clause's values per instance are computed once, over the whole results
    (:func:`_with_clause_values`), and a part's verdicts read its instances' values from them,
    as a Monte Carlo run's verdicts read those of its chunks: the clause's processing (filters,
    windows, Sperling, limits) is not run again on the histories of every speed.
    """

    def __init__(self, ds: xr.Dataset, codes: list[str], inputs: dict[str, Any],
                 keys: Iterable[tuple[str, str]] | None = None):
        from .context import saved_sample_settings

        ds = _with_clause_values(ds, codes, inputs)
        self.ds, self.codes, self.inputs = ds, codes, inputs
        # the verdicts' statistic over samples: a part's value is the verdict's at that speed
        self.settings = saved_sample_settings(ds)
        self.keys = None if keys is None else set(keys)
        self._cache: dict[tuple, dict] = {}

    def _evaluate(self, key: tuple) -> dict[tuple[str, str], Any]:
        from ..checks import evaluate, evaluate_code, load_code

        part = self.ds.isel({d: [i] for d, i in key})
        if self.keys is None:
            return _keyed(evaluate(part, self.codes, inputs=self.inputs, **self.settings))
        out: dict[tuple[str, str], Any] = {}
        for name in self.codes:
            code = load_code(name)
            wanted = [((code.id, c.id or str(i)), c) for i, c in enumerate(code.checks)]
            wanted = [(k, c) for k, c in wanted if k in self.keys]
            if wanted:
                sub = code.model_copy(update={"checks": [c for _, c in wanted]})
                out.update(zip((k for k, _ in wanted), evaluate_code(part, sub, inputs=self.inputs, **self.settings),
                               strict=True))
        return out

    def prefetch(self, indices: Sequence[dict[str, int]], *, parallel: bool | None = None) -> None:
        from ._parallel import split_map

        keys = [k for k in dict.fromkeys(tuple(sorted(i.items())) for i in indices) if k not in self._cache]
        # a part takes some 50 ms: from 8 of them a second process gains more than it costs
        self._cache.update(zip(keys, split_map(self._evaluate, keys, parallel=parallel, min_items=8), strict=True))

    def at(self, **index: int) -> dict[tuple[str, str], Any]:
        key = tuple(sorted(index.items()))
        if key not in self._cache:
            self._cache[key] = self._evaluate(key)
        return self._cache[key]


def _with_clause_values(ds: xr.Dataset, codes: list[str], inputs: dict[str, Any]) -> xr.Dataset:
    """The values per instance of every clause of ``codes`` (``clause_*``,
    :func:`~tbi_taichi.checks.clause_instance_values`), which ``evaluate`` reads instead of
    processing the histories, with what a verdict from them reads of the results besides
    (``converged``, ``residual`` and ``iterations``: the notes on instances that did not
    converge), so that a part is a copy of these few variables; ``ds`` as it is where it
    holds the values for these inputs already (a Monte Carlo run's results)."""
    from ..checks import clause_instance_values
    from ..checks.montecarlo import _inputs_key

    if not codes or ("clause_utilisation" in ds and ds.attrs.get("clause_inputs") == _inputs_key(dict(inputs or {}))):
        return ds
    values = clause_instance_values(ds, codes, inputs)
    out = values.merge(ds[[n for n in ("converged", "residual", "iterations") if n in ds]], combine_attrs="override")
    out.attrs = {**ds.attrs, "clause_inputs": values.attrs["clause_inputs"]}
    return out


def _has_value(v: Any) -> bool:
    return v is not None and v.status in ("pass", "fail", *ADVISORY_STATUS.values()) and v.value is not None and np.isfinite(v.value)


def _limit_label(v: Any) -> str:
    return "limit (unconfirmed)" if not v.confirmed else "limit"


def _figure_id(kind: str, code: str, check: str) -> str:
    """The figure's id, ``kind-code-check`` in lower case with hyphens for spaces: the HTML and
    Word reports key each figure's picture by it, so every kind builds it alike."""
    return f"{kind}-{code}-{check}".lower().replace(" ", "-")


def _interval_bounds(x: tuple[float, ...], lower: xr.DataArray, upper: xr.DataArray) -> list[Series]:
    """The two bounds of an exceedance probability's 95 % Clopper–Pearson interval over ``x``."""
    return [Series("95 % interval, lower", x, tuple(map(float, lower.values)), "bound"),
            Series("95 % interval, upper", x, tuple(map(float, upper.values)), "bound")]


def maxima_figure(v: Any, key: tuple[str, str], parts: _PartVerdicts, speeds: np.ndarray, number: int) -> Figure | None:
    unit, f = _display(v.unit)
    xs, ys, lx, ly = [], [], [], []
    for i, s in enumerate(speeds):
        pv = parts.at(speed=i).get(key)
        if not _has_value(pv):
            continue
        xs.append(float(s))
        ys.append(float(pv.value) * f)
        if pv.limit is not None and np.isfinite(pv.limit):
            lx.append(float(s))
            ly.append(float(pv.limit) * f)
    if not xs:
        return None
    series = [Series(v.title, tuple(xs), tuple(ys), "line")]
    if lx:
        series.append(Series(_limit_label(v), tuple(lx), tuple(ly), "limit"))
    mark = " — limit NOT CONFIRMED" if not v.confirmed else ""
    return Figure(
        id=_figure_id("maxima", v.code, key[1]),
        kind="maxima",
        title=f"{v.title} against speed{mark}",
        caption=(f"Figure {number}. {v.title}: {v.statistic} at each speed, with the limit of "
                 f"{v.code} {v.clause}{' (unconfirmed)' if not v.confirmed else ''}."),
        xlabel="speed [km/h]",
        ylabel=f"{v.quantity} [{unit}]",
        series=tuple(series),
        unconfirmed=not v.confirmed,
        table=maxima_table(v, key, parts, speeds),
    )


def maxima_table(v: Any, key: tuple[str, str], parts: _PartVerdicts, speeds: np.ndarray) -> FigureTable:
    """The maxima figure's numbers at every speed, in the figure's units: the clause's value,
    its limit, the utilisation, the status and where it governs (sample, point, car …); a
    speed where the clause has no value says why (its status)."""
    from .context import _governing_text

    unit, f = _display(v.unit)

    def num(x: Any, factor: float = 1.0) -> str:
        if x is None or np.isnan(x):
            return "–"
        return "∞" if np.isinf(x) else format_number(float(x) * factor)  # ∞: Q/P of a lifted wheel

    rows = []
    for i, s in enumerate(speeds):
        pv = parts.at(speed=i).get(key)
        if pv is None:
            continue
        where = {k: g for k, g in _instance_coords(pv.governing).items() if k != "speed"}
        rows.append((f"{float(s):g}", num(pv.value, f), num(pv.limit, f), num(pv.utilisation), pv.status,
                     _governing_text(where)))
    return FigureTable(("speed [km/h]", f"value [{unit}]", f"limit [{unit}]", "utilisation", "status",
                        "governing"), tuple(rows))


def _governing_speed_index(v: Any, ds: xr.Dataset) -> int:
    """Index of the speed of a verdict's governing case (the first speed where it names none)."""
    gs = _instance_coords(v.governing).get("speed")
    return int(np.argmin(np.abs(ds["speed"].values - float(gs)))) if gs is not None else 0


def exceedance_figure(v: Any, key: tuple[str, str], parts: _PartVerdicts, ds: xr.Dataset, number: int) -> Figure | None:
    """Empirical exceedance of the clause value over the samples at the governing speed.

    Plotting position: P(X > x_(i)) = 1 - i/(M+1) for the i-th smallest of M samples (Weibull),
    which never claims probability 0 or 1 from a finite set.
    """
    speeds = ds["speed"].values
    i_speed = _governing_speed_index(v, ds)
    unit, f = _display(v.unit)
    values = []
    limit = None
    for j in range(ds.sizes["sample"]):
        pv = parts.at(speed=i_speed, sample=j).get(key)
        if _has_value(pv):
            values.append(float(pv.value) * f)
            if pv.limit is not None and np.isfinite(pv.limit):
                limit = float(pv.limit) * f
    if len(values) < 2:
        return None
    x = np.sort(values)
    m = x.size
    p = 1.0 - np.arange(1, m + 1) / (m + 1)
    series = [Series(f"{m} samples at {float(speeds[i_speed]):g} km/h", tuple(map(float, x)), tuple(map(float, p)), "step")]
    gumbel = _gumbel_series(x, limit)
    if gumbel is not None:
        series.append(gumbel)
    if limit is not None:
        series.append(Series(_limit_label(v), (limit, limit), (0.0, 1.0), "limit"))
    return Figure(
        id=_figure_id("exceedance", v.code, key[1]),
        kind="exceedance",
        title=f"{v.title}: exceedance over the irregularity samples",
        caption=(f"Figure {number}. Empirical probability that {v.title.lower()} exceeds a value, "
                 f"over {m} irregularity samples at the governing speed {float(speeds[i_speed]):g} km/h "
                 f"(plotting position 1 − i/(M+1))"
                 + (", with the Gumbel (maxima) distribution fitted to the samples by L-moments." if gumbel else ".")),
        xlabel=f"{v.quantity} [{unit}]",
        ylabel="exceedance probability",
        series=tuple(series),
        unconfirmed=not v.confirmed,
    )


def _gumbel_series(x: np.ndarray, limit: float | None) -> Series | None:
    """P(X > x) of the Gumbel fitted to the samples (checks.statistics.gumbel_fit), over the
    samples' range and on to the limit; ``None`` where no fit exists (one value, infinities)."""
    from ..checks import statistics as st

    loc, scale = st.gumbel_fit(np.asarray(x, float))
    if not (np.isfinite(loc) and np.isfinite(scale) and scale > 0):
        return None
    lo, hi = float(np.min(x)), float(np.max(x))
    if limit is not None and np.isfinite(limit):
        hi = max(hi, float(limit))
    grid = np.linspace(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo), 60)
    return Series("Gumbel fit", tuple(map(float, grid)), tuple(map(float, st.gumbel_exceedance(grid, loc, scale))), "line")


def _clause_index(ds: xr.Dataset, v: Any) -> int | None:
    """Position of a verdict's clause on the results' ``clause`` coordinate (None: not there)."""
    if "clause_code" not in ds or "exceedance_probability" not in ds:
        return None
    codes = np.asarray(ds["clause_code"].values).astype(str)
    checks = np.asarray(ds["clause_check"].values).astype(str)
    hit = np.flatnonzero((codes == v.code) & (checks == v.check_id))
    return int(hit[0]) if hit.size else None


def _at(ds: xr.Dataset, da: xr.DataArray, v: Any) -> xr.DataArray:
    """``da`` at the verdict's variant/record (the first where it names none): over speed."""
    for d in [d for d in da.dims if d not in ("speed", "n_samples_used", "bound")]:
        want = (v.exceedance_at or {}).get(d)
        da = da.sel({d: want}) if want is not None and d in da.coords else da.isel({d: 0})
    return da


def probability_figure(v: Any, ds: xr.Dataset, number: int) -> Figure | None:
    """Exceedance probability of a clause against speed, with its 95 % interval and the
    Gumbel estimate (results ``exceedance_*``)."""
    i = _clause_index(ds, v)
    if i is None or "speed" not in ds["exceedance_probability"].dims:
        return None
    one = ds.isel(clause=i)
    p = _at(ds, one["exceedance_probability"], v)
    if not np.isfinite(p.values).any():
        return None
    x = tuple(map(float, p["speed"].values))
    series = [
        Series("exceedance probability (fraction of samples)", x, tuple(map(float, p.values)), "line"),
        *_interval_bounds(x, _at(ds, one["exceedance_ci_lower"], v), _at(ds, one["exceedance_ci_upper"], v)),
        Series("Gumbel estimate", x, tuple(map(float, _at(ds, one["exceedance_gumbel"], v).values)), "line"),
    ]
    n = ds.sizes.get("sample", 1)
    return Figure(
        id=_figure_id("probability", v.code, v.check_id),
        kind="probability",
        title=f"{v.title}: probability that the limit is exceeded, against speed",
        caption=(f"Figure {number}. {v.code} {v.clause}: fraction of the {n} irregularity samples whose value "
                 f"exceeds the limit at each speed, its 95 % Clopper–Pearson interval, and the estimate of the "
                 f"Gumbel distribution fitted to the samples. The code file gives no target probability for "
                 f"this clause."),
        xlabel="speed [km/h]",
        ylabel="exceedance probability",
        series=tuple(series),
        unconfirmed=not v.confirmed,
    )


def convergence_figure(v: Any, ds: xr.Dataset, number: int) -> Figure | None:
    """The exceedance probability and its interval as samples are added (results
    ``exceedance_convergence``), at the speed of the verdict's exceedance probability."""
    i = _clause_index(ds, v)
    if i is None or "exceedance_convergence" not in ds or v.exceedance_at is None:
        return None
    conv = ds["exceedance_convergence"].isel(clause=i)
    speed = v.exceedance_at.get("speed_kmh")
    if speed is not None and "speed" in conv.dims:
        conv = conv.sel(speed=speed)
    conv = _at(ds, conv, v)
    if not np.isfinite(conv.values).any():
        return None
    n = tuple(map(float, conv["n_samples_used"].values))
    series = [
        Series("estimate", n, tuple(map(float, conv.sel(bound="estimate").values)), "line"),
        *_interval_bounds(n, conv.sel(bound="lower"), conv.sel(bound="upper")),
    ]
    where = f" at {float(speed):g} km/h" if speed is not None else ""
    return Figure(
        id=_figure_id("convergence", v.code, v.check_id),
        kind="convergence",
        title=f"{v.title}: exceedance probability as samples are added{where}",
        caption=(f"Figure {number}. {v.code} {v.clause}: the exceedance probability{where} and its 95 % "
                 f"Clopper–Pearson interval from the first n samples: the samples are enough where the "
                 f"interval is as narrow as the verdict needs (see [assessment] max_interval_width)."),
        xlabel="samples used",
        ylabel="exceedance probability",
        series=tuple(series),
        unconfirmed=not v.confirmed,
    )


def _governing_instance(ds: xr.Dataset, name: str, verdicts: Sequence[Any], quantities: tuple[str, ...]) -> tuple[dict, str]:
    """The instance (speed, sample[, point]) whose history to show, and why."""
    cands = [v for v in verdicts if v.quantity in quantities and v.utilisation is not None
             and "speed" in _instance_coords(v.governing)]
    if cands:
        v = max(cands, key=lambda v: v.utilisation)
        return _instance_coords(v.governing), f"governing case of {v.code} {v.clause} ({v.title})"
    da = ds[f"{name}_max"] if f"{name}_max" in ds else abs(ds[name]).max("time")
    da = da.fillna(-np.inf)
    flat = int(np.argmax(da.values))
    idx = np.unravel_index(flat, da.shape)
    g = {d: (da[d].values[i].item() if d in da.coords else int(i)) for d, i in zip(da.dims, idx, strict=True)}
    return g, f"instance of the largest {name.replace('_', ' ')} (no clause governs it)"


def _select(ds: xr.Dataset, name: str, g: dict) -> xr.DataArray:
    da = ds[name]
    dims = ("speed", "sample", "point", "record", "variant")
    sel = {d: g[d] for d in dims if d in da.dims and d in g}
    da = da.sel({d: v for d, v in sel.items() if d in da.coords})
    da = da.isel({d: v for d, v in sel.items() if d not in da.coords})
    for d in dims:
        if d in da.dims:  # the governing case does not say: take the first
            da = da.isel({d: 0})
    return da


def history_figure(ds: xr.Dataset, spec: tuple, verdicts: Sequence[Any], number: int) -> Figure | None:
    name, what, unit, factor, quantities = spec
    if name not in ds or "time" not in ds[name].dims:
        return None
    g, why = _governing_instance(ds, name, verdicts, quantities)
    da = _select(ds, name, g)
    t = ds["time"].values
    series = []
    where = ""
    shows = ""
    if name in ("wheel_force_z", "wheel_force_y"):
        da, where, shows = _largest_wheelset(ds, da, name)
        for w in da["wheel"].values:
            series.append(_history_series(f"{w} wheel", t, da.sel(wheel=w).values * factor))
    elif name in ("carbody_acc_z", "carbody_acc_y"):
        da, where, shows = _governing_car(ds, da, name, g)
        series.append(_history_series(where, t, da.values * factor))
    elif name == "wind_speed":
        where = "mid-bridge"
        series.append(_history_series(where, t, da.values * factor))
    else:
        where = str(da["point"].values) if "point" in da.coords else "the first support" if name == "ground_acc" else ""
        series.append(_history_series(where, t, da.values * factor))
    series = [s for s in series if s.x]
    if not series:
        return None
    speed = g.get("speed", float(ds["speed"].values[0]))
    sample = g.get("sample", 0)
    if "record" in ds.dims:  # an earthquake run: which record (at which arrival time) it is
        sample = f"{sample}, record {g.get('record', int(ds['record'].values[0]))}"
    return Figure(
        id=f"history-{name}".replace("_", "-"),
        kind="history",
        title=f"{what}, {where}, {float(speed):g} km/h, sample {sample}",
        caption=(f"Figure {number}. {what} at {where}: time history at {float(speed):g} km/h, "
                 f"irregularity sample {sample}, the {why}.{shows} As computed (bridge modes up to the "
                 f"modal cut-off), before any filter a clause applies."),
        xlabel="time [s]",
        ylabel=f"{what} [{unit}]",
        series=tuple(series),
    )


def _peak_over_time(da: xr.DataArray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return np.nan_to_num(np.nanmax(np.abs(da.transpose(..., "time").values), axis=-1), nan=-np.inf)


def _governing_car(ds: xr.Dataset, da: xr.DataArray, name: str, g: dict) -> tuple[xr.DataArray, str, str]:
    """The history of the car whose maximum governs at this instance (``{name}_max_per_car``),
    where it was kept; else the kept car with the largest peak, and a sentence that says so.
    Only the car centre's history is kept: the sentence says what the maximum also covers."""
    kept = [int(c) for c in da["car"].values]
    per_car = f"{name}_max_per_car"
    governing = None
    if per_car in ds:
        m = _select(ds, per_car, g)
        if "car_all" in m.dims and np.isfinite(m.values).any():
            governing = int(m["car_all"].values[int(np.nanargmax(m.values))])
    peaks = _peak_over_time(da)
    where = _governing_point(ds, name, g, governing) if governing is not None else ""
    if governing in kept and peaks[kept.index(governing)] > -np.inf:
        car = governing
        shows = f" Car {car} governs the maximum at this instance{where}."
    else:
        car = kept[int(np.argmax(peaks))]
        shows = (f" Car {governing} governs the maximum at this instance{where}, but its history was not kept "
                 f"(outputs.cars): shown is car {car}, the kept car of the largest peak."
                 if governing is not None else f" Shown is car {car}, the kept car of the largest peak.")
    peak = peaks[kept.index(car)]
    shows += (f" The history is at the car centre (its peak {format_number(float(peak))} m/s²); the maxima of the "
              "verdicts also cover the points above the bogie centres.")
    return da.sel(car=car), f"car {car}", shows


def _governing_point(ds: xr.Dataset, name: str, g: dict, car: int) -> str:
    """``" (1.44 m/s² above bogie 2)"``: the maximum of ``car`` at this instance and the car-body
    point it is at (``{name}_max_point``, :data:`tbi_taichi.results.FLOOR_POINTS`); ``""`` where
    the results do not say."""
    from ..results import FLOOR_POINTS

    per_car = _select(ds, f"{name}_max_per_car", g).sel(car_all=car)
    value = float(per_car)
    if not np.isfinite(value):
        return ""
    text = f"{format_number(value)} m/s²"
    if f"{name}_max_point" in ds:
        point = float(_select(ds, f"{name}_max_point", g).sel(car_all=car))
        if np.isfinite(point) and 0 <= point < len(FLOOR_POINTS):
            text += f" at the {FLOOR_POINTS[int(point)]}" if int(point) == 0 else f" {FLOOR_POINTS[int(point)]}"
    return f" ({text})"


def _largest_wheelset(ds: xr.Dataset, da: xr.DataArray, name: str) -> tuple[xr.DataArray, str, str]:
    """The kept wheelset (outputs.wheelsets) of the largest force at this instance: the verdicts'
    maxima are over every wheel of the train, whose histories are not all kept."""
    if name == "wheel_force_z" and "static_wheel_load" in ds:
        dynamic = da - ds["static_wheel_load"]  # the unloading and the overload both count
    else:
        dynamic = da
    peaks = _peak_over_time(dynamic).max(axis=-1) if "wheel" in dynamic.dims else _peak_over_time(dynamic)
    i = int(np.argmax(peaks))
    wheelset = int(da["wheelset"].values[i])
    shows = (f" Wheelset {wheelset} is the kept wheelset (outputs.wheelsets) of the largest "
             f"{'|P − P̄|' if name == 'wheel_force_z' else '|Q|'}; the verdicts' maxima are over every wheel of the train.")
    return da.isel(wheelset=i), f"wheelset {wheelset}", shows


def derailment_figure(ds: xr.Dataset, verdicts: Sequence[Any], number: int) -> Figure | None:
    """The derailment quotient Q/P = |Q|/P of both wheels of the kept wheelset of the largest
    Q/P, at the instance of the Q/P clause of the largest utilisation, with that clause's limit
    (results ``derailment_coefficient``, written by the 3D model where wheel histories are kept)."""
    name = "derailment_coefficient"
    if name not in ds or "time" not in ds[name].dims:
        return None
    g, why = _governing_instance(ds, name, verdicts, (name,))
    da = _select(ds, name, g)
    with np.errstate(invalid="ignore"):
        peaks = np.nanmax(np.nan_to_num(da.transpose("wheelset", "wheel", "time").values, nan=-np.inf), axis=(1, 2))
    i = int(np.argmax(peaks))
    wheelset = int(da["wheelset"].values[i])
    one = da.isel(wheelset=i)
    t = ds["time"].values
    series = [_history_series(f"{w} wheel", t, one.sel(wheel=w).values) for w in one["wheel"].values]
    series = [s for s in series if s.x]
    if not series:
        return None
    lifted = bool(np.isinf(one.values).any())
    limited = [v for v in verdicts if v.quantity == name and v.limit is not None and np.isfinite(v.limit)]
    limit_text, unconfirmed = "", False
    if limited:
        v = max(limited, key=lambda v: -np.inf if v.utilisation is None else v.utilisation)
        series.append(Series(f"{_limit_label(v)} ({v.code} {v.clause})", (float(t[0]), float(t[-1])),
                             (float(v.limit), float(v.limit)), "limit"))
        limit_text = f" The dashed line is the limit of {v.code} {v.clause}{'' if v.confirmed else ' (unconfirmed)'}."
        unconfirmed = not v.confirmed
    speed = g.get("speed", float(ds["speed"].values[0]))
    sample = g.get("sample", 0)
    return Figure(
        id="history-derailment-coefficient",
        kind="history",
        title=f"Derailment quotient Q/P, wheelset {wheelset}, {float(speed):g} km/h, sample {sample}",
        caption=(f"Figure {number}. Derailment quotient Q/P (lateral over vertical wheel/rail force, each wheel) "
                 f"of wheelset {wheelset}, the kept wheelset (outputs.wheelsets) of the largest Q/P, at "
                 f"{float(speed):g} km/h, irregularity sample {sample}, the {why}. From the unfiltered forces, "
                 f"before any filter, sliding mean or window a clause applies; the verdicts' maxima are over "
                 f"every wheel of the train.{limit_text}"
                 + (" Where P reaches 0 the wheel would lift and Q/P is infinite: those instants are not drawn."
                    if lifted else "")),
        xlabel="time [s]",
        ylabel="Q/P [–]",
        series=tuple(series),
        unconfirmed=unconfirmed,
    )


def _history_series(label: str, t: np.ndarray, y: np.ndarray) -> Series:
    ok = np.isfinite(y)  # histories are NaN past each instance's own end
    return Series(label, tuple(map(float, t[ok])), tuple(map(float, y[ok])), "line")


def build_figures(ds: xr.Dataset, verdicts: Sequence[Any], inputs: dict[str, Any]) -> tuple[tuple[Figure, ...], tuple[str, ...]]:
    """Every figure of the report, numbered in order, and notes on what could not be drawn."""
    codes = list(dict.fromkeys(v.code for v in verdicts))
    figures: list[Figure] = []
    notes: list[str] = []
    valued = [(k, v) for k, v in _keyed(verdicts).items() if _has_value(v)]
    # the figures read only the clauses with a value: only those are evaluated per speed
    parts = _PartVerdicts(ds, codes, inputs, keys=[k for k, _ in valued])
    if "speed" in ds.dims and valued:
        parts.prefetch([{"speed": i} for i in range(ds.sizes["speed"])])
    if "speed" in ds.dims:
        for key, v in valued:
            fig = maxima_figure(v, key, parts, ds["speed"].values, len(figures) + 1)
            if fig is not None:
                figures.append(fig)
    for spec in HISTORIES:
        fig = history_figure(ds, spec, verdicts, len(figures) + 1)
        if fig is not None:
            figures.append(fig)
    fig = derailment_figure(ds, verdicts, len(figures) + 1)
    if fig is not None:
        figures.append(fig)
    if "time" not in ds.coords:
        notes.append("The run kept no histories (outputs.histories = false): no time-history figures.")
    if ds.sizes.get("sample", 1) > 1:
        parts.prefetch([{"speed": i, "sample": j} for i in dict.fromkeys(_governing_speed_index(v, ds) for _, v in valued)
                        for j in range(ds.sizes["sample"])])
        for key, v in valued:
            fig = exceedance_figure(v, key, parts, ds, len(figures) + 1)
            if fig is not None:
                figures.append(fig)
        # from the results' Monte Carlo variables (run() writes them where samples > 1)
        for make in (probability_figure, convergence_figure):
            for _, v in valued:
                fig = make(v, ds, len(figures) + 1)
                if fig is not None:
                    figures.append(fig)
    notes.append("The results hold the bridge's frequencies and mode kinds but not its mode shapes: "
                 "the modes are given as a table.")
    return tuple(figures), tuple(notes)
