"""The HTML report: one self-contained file (CSS and figures inline, no network)."""

from __future__ import annotations

import base64
from importlib.resources import files
from pathlib import Path

import jinja2

from .context import ReportContext, format_number, verdict_groups

__all__ = ["render_html", "write_html"]


def _template_text(name: str) -> str:
    return files("tbi_taichi.templates").joinpath(name).read_text(encoding="utf-8")


def render_html(ctx: ReportContext, pngs: dict[str, bytes] | None = None) -> str:
    """The report as an HTML string; ``pngs`` (figure id → PNG) saves drawing them again."""
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined,
                             trim_blocks=True, lstrip_blocks=True)
    env.filters["num"] = format_number
    template = env.from_string(_template_text("report.html.j2"))
    pngs = dict(pngs or {})
    if any(f.id not in pngs for f in ctx.figures):
        from .figures import render_png

        pngs.update({f.id: render_png(f) for f in ctx.figures if f.id not in pngs})
    figures = [(f, base64.b64encode(pngs[f.id]).decode("ascii")) for f in ctx.figures]
    return template.render(ctx=ctx, css=_template_text("report.css"), figures=figures,
                           verdict_groups=verdict_groups(ctx))


def write_html(ctx: ReportContext, path: Path, pngs: dict[str, bytes] | None = None) -> Path:
    path = Path(path)
    path.write_text(render_html(ctx, pngs), encoding="utf-8")
    return path
