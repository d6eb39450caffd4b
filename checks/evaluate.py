"""Verdicts: every clause of every requested code, evaluated against a results dataset.

For each check: the quantity per instance and location (``quantities``), the limit from the
code file (number, formula or cases, with named inputs from the results or the caller), the
utilisation, a statistic over all instance dimensions (every dimension but point, car,
wheelset, wheel, span, time), and the governing instance. A clause never disappears: where it
cannot be evaluated it comes back "not computed" or "not applicable" with the reason.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from .formula import evaluate_formula, formula_names
from .quantities import (
    LOCATION_DIMS,
    QUANTITIES,
    Context,
    NotApplicable,
    NotComputed,
    describe_processing,
    span_length_input,
)
from .schema import (
    INPUTS,
    UNIT_FACTORS,
    Case,
    Check,
    Code,
    Table,
    condition_holds,
    describe_condition,
    load_code,
)

__all__ = ["Verdict", "evaluate", "evaluate_code", "STATUSES"]

STATUSES = ("pass", "fail", "not applicable", "not computed")

InstanceStatistic = str | Callable[[xr.DataArray, list[str]], xr.DataArray]


@dataclass(frozen=True)
class Verdict:
    """The outcome of one clause. The field names are stable: reports and ``--json`` read them.

    Attributes
    ----------
    code
        id of the code file (``"TB10621-2014"``, ``"EN1990-A2"`` …).
    clause
        the clause of the code (``"A2.4.4.2.1(4)P"``).
    title
        what the clause checks, in words.
    category
        ``"bridge"``, ``"running safety"`` or ``"comfort"``.
    quantity
        quantity name of the code file (``deck_acc_z``, ``derailment_coefficient`` …).
    statistic
        how the value was obtained: processing and statistic within an instance, then the
        statistic over the instances (``"20 Hz low-pass (order 4), max; max over instances"``).
    value, limit
        governing value and its limit, in ``unit``; ``None`` where not known.
    unit
        unit of value and limit (``m/s2``, ``mm/3m``, ``kN``, ``-`` …).
    utilisation
        value/limit for an upper limit, limit/value for a lower one (> 1 fails); ``None``
        where not evaluated.
    governing
        the governing instance and location: ``speed_kmh``, ``sample``, ``record``,
        ``variant`` (where the results have them) and ``point``, ``car``, ``wheelset``,
        ``wheel``, ``span`` (where the quantity has them). With a statistic over instances
        other than ``max``, the key ``instances`` says which.
    status
        one of ``STATUSES``: ``"pass"``, ``"fail"``, ``"not applicable"``, ``"not computed"``.
    reason
        why (always given for "not applicable" and "not computed"), or how the value was
        obtained and what was assumed.
    confirmed
        ``False`` when any value the verdict rests on (limit, processing, case) is marked
        unconfirmed in the code file.
    source
        where the clause's values come from (standard and secondary source).
    check_id
        id of the check within its code file (unique per file).
    advisory
        an advisory verdict informs (e.g. "dynamic analysis required") and does not set
        the exit code.
    notes
        the individual notes joined into ``reason``.
    """

    code: str
    clause: str
    title: str
    category: str
    quantity: str
    statistic: str
    value: float | None
    limit: float | None
    unit: str
    utilisation: float | None
    governing: dict[str, Any]
    status: str
    reason: str
    confirmed: bool
    source: str
    check_id: str = ""
    advisory: bool = False
    notes: list[str] = field(default_factory=list)


# --------------------------------------------------------------------------- inputs


ASSESSMENT_TABLE = "[assessment]"


def _example(name: str) -> str:
    spec = INPUTS[name]
    return f'"{spec.choices[0]}"' if spec.choices else "..."


def validate_inputs(inputs: dict[str, Any]) -> None:
    """Check names and values of the named inputs (the ``[assessment]`` table of bridge.toml).

    Raises
    ------
    ValueError
        one line naming the key: unknown name (with the closest known one), a text value
        outside the choices, or a non-number where a number is needed.
    """
    import difflib

    for name, value in inputs.items():
        spec = INPUTS.get(name)
        if spec is None:
            close = difflib.get_close_matches(name, INPUTS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f" (known: {', '.join(sorted(INPUTS))})"
            raise ValueError(f"{ASSESSMENT_TABLE} {name}: unknown input{hint}")
        if spec.choices is not None:
            if value not in spec.choices:
                raise ValueError(
                    f"{ASSESSMENT_TABLE} {name}: {value!r} is not one of "
                    + ", ".join(repr(c) for c in spec.choices)
                )
        elif isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{ASSESSMENT_TABLE} {name}: expected a number in {spec.unit}, got {value!r}")


class _Env:
    """Named inputs of one check: from its defines and tables, the results, or the caller."""

    def __init__(self, ds: xr.Dataset, check: Check, inputs: dict[str, Any], values: xr.DataArray | None):
        self.ds = ds
        self.check = check
        self.inputs = inputs
        self.values = values
        self.confirmed = True
        self.notes: list[str] = []
        self._cache: dict[str, Any] = {}

    def __call__(self, name: str) -> Any:
        if name not in self._cache:
            self._cache[name] = self._resolve(name)
        return self._cache[name]

    def _resolve(self, name: str) -> Any:
        if name in self.check.define:
            picked = pick_cases(self.check.define[name], self, key="value")
            if not bool(np.isfinite(np.asarray(picked.values, dtype=float)).any()):
                raise NotComputed(
                    f"no case of `{name}` matches the inputs ({_cases_text(self.check.define[name])})"
                )
            self.confirmed &= picked.confirmed
            return picked.values
        if name in self.check.tables:
            table = self.check.tables[name]
            self.confirmed &= table.confirmed
            return _interpolate(table, self(table.across), self(table.between), name)
        attr = self._from_results(name)
        given = self.inputs.get(name)
        if attr is not None and given is not None and not _same(attr, given):
            raise ValueError(f"inputs.{name}: {given!r} contradicts the results ({attr!r})")
        if given is not None:
            return given
        if attr is not None:
            return attr
        spec = INPUTS.get(name)
        if spec is None:
            raise NotComputed(f"needs `{name}`, which neither the results nor the inputs give")
        unit = f" [{spec.unit}]" if spec.unit != "-" else ""
        raise NotComputed(
            f"needs input {name} ({spec.description}{unit}): give it in {ASSESSMENT_TABLE} "
            f"{name} = {_example(name)}"
        )

    def _from_results(self, name: str) -> Any:
        ds = self.ds
        if name == "span_length":
            return span_length_input(ds, self.values if self.values is not None else xr.DataArray(0.0))
        if name == "speed_kmh":
            if self.values is not None and "speed" in self.values.coords:
                return self.values["speed"].astype(float)
            return None
        if name == "span_count":
            spans = ds.attrs.get("span_lengths_m")
            return None if spans is None else float(len(np.atleast_1d(spans)))
        if name == "static_axle_load_kn":
            # the lightest axle of the train: the maximum H it is compared with is over every
            # wheelset (files written before this variable: the kept wheelsets' lightest)
            if "static_axle_load_min" in ds:
                return float(ds["static_axle_load_min"]) / 1000.0
            if "static_wheel_load" not in ds:
                return None
            wheels = ds["static_wheel_load"]
            axle = wheels.sum("wheel") if "wheel" in wheels.dims else 2.0 * wheels
            return float(axle.min()) / 1000.0
        if name in ds.attrs:
            value = ds.attrs[name]
            return value if isinstance(value, str) else float(value)
        modes = _modes(ds)
        if name == "first_vertical_frequency_hz" and len(modes["vertical"]) >= 1:
            return modes["vertical"][0]
        if name == "third_vertical_frequency_hz":
            return self._third_vertical(modes["vertical"])
        if name == "first_lateral_frequency_hz" and len(modes["lateral"]) >= 1:
            return modes["lateral"][0]
        return None


    def _third_vertical(self, vertical: list[float]) -> Any:
        """f3 of the member (EN 1990 A2.4.4.2.1 means the span, not the whole bridge).

        One span: the bridge's third vertical mode. Several simply supported spans: the
        bridge's vertical modes cluster span by span, so its third mode is not the span's;
        the span's f3 is then 9·f1, from the Euler–Bernoulli simply supported beam
        f_n = n²·f_1 (a note says so). Continuous girders: only an input can give it.
        """
        spans = self.ds.attrs.get("span_lengths_m")
        n_spans = None if spans is None else len(np.atleast_1d(spans))
        if n_spans == 1 and len(vertical) >= 3:
            return vertical[2]
        continuity = self.inputs.get("continuity", self.ds.attrs.get("continuity"))
        if n_spans is not None and n_spans > 1 and continuity == "simply-supported" and vertical:
            f1 = float(self.inputs.get("first_vertical_frequency_hz", vertical[0]))
            self.notes.append(
                f"f3 of a span taken as 9·f1 = {9 * f1:.1f} Hz (simply supported Euler–Bernoulli "
                "beam, f_n = n²·f1); give third_vertical_frequency_hz to override"
            )
            return 9.0 * f1
        return None


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    return bool(np.allclose(np.asarray(a, dtype=float), float(b), rtol=1e-9))


def _modes(ds: xr.Dataset) -> dict[str, list[float]]:
    freqs = ds.attrs.get("mode_frequencies_hz")
    kinds = ds.attrs.get("mode_kinds")
    out: dict[str, list[float]] = {"vertical": [], "lateral": []}
    if freqs is None or kinds is None:
        return out
    for f, k in zip(np.atleast_1d(freqs), np.atleast_1d(kinds), strict=False):
        if k in out:
            out[k].append(float(f))
    return out


def _interpolate(table: Table, across: Any, between: Any, name: str) -> xr.DataArray:
    """Fig. A2.3-style lookup: along each curve in ``across``, then between curves."""
    at = np.array([c.at for c in table.curves])

    def one(x: float, b: float) -> float:
        if (b < at[0] and not table.clamp_below) or (b > at[-1] and not table.clamp_above):
            return float("nan")
        along = np.array([np.interp(x, c.x, c.y) for c in table.curves])
        return float(np.interp(b, at, along))

    across_da = xr.DataArray(across) if not isinstance(across, xr.DataArray) else across
    between_da = xr.DataArray(between) if not isinstance(between, xr.DataArray) else between
    out = xr.apply_ufunc(np.vectorize(one, otypes=[float]), across_da, between_da)
    if not bool(np.isfinite(out.values).any()):
        raise NotComputed(
            f"table `{name}` has no curve for {table.between} = {np.unique(between_da.values)} "
            f"(curves at {at.min():g}..{at.max():g})"
        )
    return out


@dataclass
class _Limit:
    """A limit per instance-location; NaN where no case holds or the limit is not known."""

    values: xr.DataArray
    confirmed: bool = True
    missing: Any = False  # where a case holds whose limit no source gives (bool array)
    missing_reasons: list[str] = field(default_factory=list)


def pick_cases(cases: list[Case], env: _Env, key: str = "limit") -> _Limit:
    """The value of the first case whose conditions hold, element by element.

    NaN where no case holds; where the first case that holds is a ``limit_missing`` case,
    NaN too, and ``missing`` marks the place with the case's reason.
    """
    result = xr.DataArray(np.nan)
    matched: Any = xr.DataArray(False)
    out = _Limit(result)
    for case in cases:
        mask: Any = xr.DataArray(True)
        for name, cond in case.when.items():
            mask = mask & xr.DataArray(condition_holds(cond, env(name)))
        new = mask & ~matched
        if not bool(new.any()):
            continue
        if case.limit_missing is not None:
            out.missing = new | out.missing
            cond = "; ".join(describe_condition(n, c) for n, c in case.when.items()) or "always"
            out.missing_reasons.append(f"{cond}: {case.limit_missing}")
        else:
            text = getattr(case, key)
            value = evaluate_formula(text, {n: env(n) for n in formula_names(text)})
            result = xr.where(new, value, result)
            out.confirmed &= case.confirmed
        matched = matched | mask
    out.values = result
    return out


def _cases_text(cases: list[Case]) -> str:
    parts = []
    for case in cases:
        if case.limit_missing is not None:
            continue
        cond = "; ".join(describe_condition(n, c) for n, c in case.when.items()) or "always"
        parts.append(f"[{cond}]")
    return " or ".join(parts)


def _limit(check: Check, env: _Env) -> _Limit:
    if check.cases is not None:
        return pick_cases(check.cases, env)
    text = check.limit
    return _Limit(xr.DataArray(evaluate_formula(text, {n: env(n) for n in formula_names(text)})))


# --------------------------------------------------------------------------- statistics


def _instance_dims(da: xr.DataArray) -> list[str]:
    return [d for d in da.dims if d not in LOCATION_DIMS and d != "time"]


def _reduce_instances(da: xr.DataArray, dims: list[str], statistic: InstanceStatistic) -> xr.DataArray:
    if callable(statistic):
        return statistic(da, dims)
    if not dims:
        return da
    if statistic == "max":
        return da.max(dims, skipna=True)
    if statistic == "mean":
        return da.mean(dims, skipna=True)
    if statistic.startswith("p"):
        q = float(statistic[1:])
        if not 0 <= q <= 100:
            raise ValueError(f"statistic_over_instances {statistic!r}: percentile outside 0..100")
        return da.quantile(q / 100.0, dim=dims, skipna=True).drop_vars("quantile")
    raise ValueError(
        f"statistic_over_instances {statistic!r}: expected 'max', 'mean', 'pNN' (e.g. 'p95') or a callable"
    )


def _statistic_name(statistic: InstanceStatistic) -> str:
    return getattr(statistic, "__name__", "custom") if callable(statistic) else statistic


def _python(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    return value


# Governing-instance keys as engineers read them: the speed coordinate is in km/h.
_GOVERNING_NAMES = {"speed": "speed_kmh"}


def _coords_at(da: xr.DataArray, flat_index: int) -> dict[str, Any]:
    index = np.unravel_index(flat_index, da.shape)
    out = {}
    for dim, i in zip(da.dims, index, strict=True):
        value = _python(da[dim].values[i]) if dim in da.coords else int(i)
        out[_GOVERNING_NAMES.get(str(dim), str(dim))] = value
    # instance first (speed, sample, record, variant), then the location
    order = {k: i for i, k in enumerate(("speed_kmh", "sample", "record", "variant", *LOCATION_DIMS))}
    return dict(sorted(out.items(), key=lambda kv: order.get(kv[0], len(order))))


def _finite(x: Any) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


def _finite_or_inf(x: Any) -> float | None:
    """A governing value as it is: an infinite one (Q/P of a lifted wheel) is a value, only NaN
    is none."""
    x = float(x)
    return None if np.isnan(x) else x


# --------------------------------------------------------------------------- verdicts


def _verdict(code: Code, check: Check, status: str, reason: str, **kw: Any) -> Verdict:
    base = dict(
        code=code.id,
        clause=check.clause,
        title=check.title,
        category=check.category,
        quantity=check.quantity,
        statistic=describe_processing(check),
        value=None,
        limit=None,
        unit=check.unit,
        utilisation=None,
        governing={},
        status=status,
        reason=reason,
        confirmed=check.confirmed and check.processing.confirmed,
        source=check.source,
        check_id=check.id,
        advisory=check.advisory,
    )
    base.update(kw)
    if "notes" in kw and not reason:
        base["reason"] = "; ".join(kw["notes"])
    return Verdict(**base)


def _governing_of(
    util: xr.DataArray, value: xr.DataArray, limit: xr.DataArray, statistic: InstanceStatistic, notes: list[str]
) -> tuple[float, float, float, dict[str, Any]]:
    """Utilisation, value, limit and coordinates of the governing instance-location."""
    inst_dims = _instance_dims(util)
    if statistic == "max":
        flat = np.nan_to_num(util.values, nan=-np.inf, posinf=np.inf).ravel()  # inf stays inf (Q/P, P ≤ 0)
        i = int(np.argmax(flat))
        return float(flat[i]), float(value.values.ravel()[i]), float(limit.values.ravel()[i]), _coords_at(util, i)
    u_stat = _reduce_instances(util, inst_dims, statistic)
    v_stat = _reduce_instances(value, inst_dims, statistic)
    flat = np.nan_to_num(np.atleast_1d(u_stat.values), nan=-np.inf, posinf=np.inf).ravel()
    i = int(np.argmax(flat))
    governing = _coords_at(u_stat, i) if u_stat.ndim else {}
    governing["instances"] = f"{_statistic_name(statistic)} over {', '.join(inst_dims) or 'none'}"
    gu, gv = float(flat[i]), float(np.atleast_1d(v_stat.values).ravel()[i])
    lim_inst = [d for d in inst_dims if d in limit.dims and limit.sizes[d] > 1]
    varies = any(float(limit.max(d).max() - limit.min(d).min()) > 0 for d in lim_inst)
    if varies:
        notes.append("the limit varies between instances: the statistic is of the utilisation")
        return gu, gv, float("nan"), governing
    gl = float(np.atleast_1d(_reduce_instances(limit, inst_dims, "max").values).ravel()[i])
    return gu, gv, gl, governing


def unconverged_instances(ds: xr.Dataset) -> list[dict[str, Any]]:
    """The instances whose inter-history iteration stopped at ``max_iterations`` without
    meeting the tolerance (the results' ``converged``): each as ``where`` (its coordinates,
    named as in a verdict's governing instance), ``residual`` (the last change) and
    ``iterations``."""
    if "converged" not in ds:
        return []
    conv = ds["converged"]
    out = []
    for i in np.flatnonzero(~conv.values.astype(bool).ravel()):
        out.append({"where": _coords_at(conv, int(i)), "residual": float(ds["residual"].values.ravel()[i]),
                    "iterations": int(ds["iterations"].values.ravel()[i])})
    return out


def _unconverged_notes(ds: xr.Dataset, value: xr.DataArray) -> list[str]:
    """The instances behind ``value`` that did not converge, named: their values are the last
    iteration's, not a converged result."""
    if "converged" not in ds or not all(d in value.dims for d in ds["converged"].dims):
        return []
    bad = unconverged_instances(ds)
    if not bad:
        return []
    named = [f"{_governing_text(b['where'])} (change {b['residual']:.2g})" for b in bad[:5]]
    more = f" and {len(bad) - 5} more" if len(bad) > 5 else ""
    return [f"NOT CONVERGED within max_iterations at {'; '.join(named)}{more}: those values are the last iteration's"]


def _governing_text(g: dict[str, Any]) -> str:
    return ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in g.items())


def evaluate_check(
    ds: xr.Dataset,
    code: Code,
    check: Check,
    inputs: dict[str, Any],
    statistic: InstanceStatistic = "max",
) -> Verdict:
    """Evaluate one clause of ``code`` against the results."""
    stat_text = f"{describe_processing(check)}; {_statistic_name(statistic)} over instances"
    ctx = Context(code=code, inputs=inputs)
    pre_env = _Env(ds, check, inputs, None)
    try:
        q = QUANTITIES[check.quantity](ds, check, ctx, pre_env)
    except NotComputed as err:
        return _verdict(code, check, "not computed", str(err), statistic=stat_text)
    except NotApplicable as err:
        return _verdict(code, check, "not applicable", str(err), statistic=stat_text)
    factor = UNIT_FACTORS[check.unit]
    value = q.values.astype(float) * factor
    notes = list(q.notes) + pre_env.notes
    confirmed = check.confirmed and q.confirmed and pre_env.confirmed
    inst_dims = _instance_dims(value)

    if check.limit_missing is not None:
        top = _reduce_instances(value, inst_dims, statistic)
        gv = float(top.max(skipna=True)) if bool(np.isfinite(top.values).any()) else None
        return _verdict(
            code, check, "not computed", f"no limit: {check.limit_missing}",
            statistic=stat_text, value=gv, confirmed=False, notes=notes,
        )

    env = _Env(ds, check, inputs, value)
    try:
        picked = _limit(check, env)
    except NotComputed as err:
        return _verdict(code, check, "not computed", str(err), statistic=stat_text, notes=notes)
    limit = picked.values
    notes += env.notes
    confirmed &= env.confirmed and picked.confirmed

    # A limit over a location the value lacks (e.g. per wheelset while only the maximum
    # over all wheelsets is known): the strictest limit governs.
    extra = [d for d in limit.dims if d not in value.dims]
    if extra:
        limit = limit.min(extra) if check.bound == "upper" else limit.max(extra)
        notes.append(f"strictest limit over {', '.join(extra)} (the value is the maximum over them)")
    missing = xr.DataArray(picked.missing)
    extra = [d for d in missing.dims if d not in value.dims]
    if extra:
        missing = missing.any(extra)
    value, limit, missing = xr.broadcast(value, limit, missing)
    with np.errstate(divide="ignore", invalid="ignore"):
        util = value / limit if check.bound == "upper" else limit / value
    has_value = np.isfinite(value.values) | np.isinf(value.values)
    missing_here = missing.values.astype(bool) & has_value
    no_limit = np.isnan(limit.values) & has_value & ~missing_here
    valid = np.isfinite(util.values) | (np.isinf(util.values) & ~np.isnan(limit.values))

    if not valid.any():
        if missing_here.any():
            return _verdict(
                code, check, "not computed", "limit not known: " + "; ".join(picked.missing_reasons),
                statistic=stat_text, notes=notes, confirmed=confirmed,
            )
        if has_value.any():
            return _verdict(
                code, check, "not applicable",
                f"no limit of this clause applies: limits are given for {_cases_text(check.cases or [])}",
                statistic=stat_text, notes=notes, confirmed=confirmed,
            )
        return _verdict(
            code, check, "not computed", "no valid samples after processing (records too short?)",
            statistic=stat_text, notes=notes, confirmed=confirmed,
        )
    if no_limit.any():
        notes.append(
            f"not applicable at {int(no_limit.sum())} of {no_limit.size} instance-locations "
            f"(limits are given for {_cases_text(check.cases or [])})"
        )
    util = util.where(valid)
    value = value.where(valid)
    gu, gv, gl, governing = _governing_of(util, value, limit, statistic, notes)
    status = "fail" if gu > 1.0 else "pass"
    if missing_here.any():
        unknown = (
            f"limit not known at {int(missing_here.sum())} of {missing_here.size} "
            f"instance-locations ({'; '.join(picked.missing_reasons)})"
        )
        if status == "pass":
            # A pass over only part of the instances would read as a pass of the clause.
            return _verdict(
                code, check, "not computed",
                f"{unknown}; where the limit is known the governing utilisation is {gu:.3g} "
                f"({_governing_text(governing)})",
                statistic=stat_text, notes=notes, confirmed=confirmed,
            )
        notes.append(unknown)
    notes += _unconverged_notes(ds, value)
    reason = "; ".join(notes)
    if check.advisory:
        reason = f"advisory (does not set the exit code): {check.note or ''} {reason}".strip()
    return _verdict(
        code, check, status, reason,
        statistic=stat_text, value=_finite_or_inf(gv), limit=_finite(gl), utilisation=float(gu),
        governing=governing, confirmed=confirmed, notes=notes,
    )


def evaluate_code(
    results: xr.Dataset,
    code: Code,
    *,
    inputs: dict[str, Any] | None = None,
    statistic_over_instances: InstanceStatistic = "max",
) -> list[Verdict]:
    """Every clause of one loaded code."""
    inputs = dict(inputs or {})
    validate_inputs(inputs)
    return [
        evaluate_check(results, code, check, inputs, statistic_over_instances) for check in code.checks
    ]


def evaluate(
    results: xr.Dataset,
    codes: Iterable[str],
    *,
    inputs: dict[str, Any] | None = None,
    statistic_over_instances: InstanceStatistic = "max",
) -> list[Verdict]:
    """Verdicts of every clause of the named codes (ids as in ``available_codes()``).

    Parameters
    ----------
    results
        the solver's results (contract of ``bridge-toml.md``).
    codes
        code ids, e.g. ``["TB10621-2014", "EN1990-A2"]``.
    inputs
        named inputs that the results do not hold (``design_speed_kmh``, ``track``,
        ``comfort_level`` …; see ``checks.INPUTS``).
    statistic_over_instances
        ``"max"`` (governing instance), ``"mean"``, ``"pNN"`` (percentile, e.g. ``"p95"``)
        or a callable ``f(DataArray, dims) -> DataArray`` over every instance dimension.

    Returns
    -------
    list of Verdict
        one per clause, in the order of the code files.
    """
    verdicts: list[Verdict] = []
    for name in codes:
        verdicts += evaluate_code(
            results, load_code(name), inputs=inputs, statistic_over_instances=statistic_over_instances
        )
    return verdicts
