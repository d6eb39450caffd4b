"""Compliance reports: one report model (``build_report_context``) from the results and the
verdicts, written as a self-contained HTML file and an editable Word document.

    ctx = build_report_context(ds, verdicts)
    write_reports(ds, verdicts, "out/", formats=["html", "docx"])
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import xarray as xr

from .context import ReportContext, build_report_context

__all__ = ["build_report_context", "write_reports", "ReportContext", "FORMATS"]

FORMATS = ("html", "docx")


def write_reports(
    ds: xr.Dataset,
    verdicts: Sequence[Any],
    directory: str | Path,
    formats: Iterable[str] = FORMATS,
    *,
    inputs: dict[str, Any] | None = None,
) -> list[Path]:
    """Write ``report.html`` and/or ``report.docx`` into ``directory``; returns their paths.

    ``inputs`` are the named inputs the verdicts were evaluated with (absent: those stored in
    the results). Each figure is drawn once and shared by both formats.
    """
    formats = list(formats)
    unknown = [f for f in formats if f not in FORMATS]
    if unknown:
        raise ValueError(f"outputs.reports: unknown format {unknown[0]!r} (known: {', '.join(FORMATS)})")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    ctx = build_report_context(ds, verdicts, inputs=inputs)
    # matplotlib is imported here, where a report is drawn, not with the package (the CLI
    # reads FORMATS on every run)
    from .figures import render_pngs

    pngs = render_pngs(ctx.figures)
    written = []
    if "html" in formats:
        from .html import write_html

        written.append(write_html(ctx, directory / "report.html", pngs))
    if "docx" in formats:
        from .docx import write_docx

        written.append(write_docx(ctx, directory / "report.docx", pngs))
    return written
