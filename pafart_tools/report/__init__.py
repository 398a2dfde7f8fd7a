"""Reports: figures (matplotlib, headless) and a self-contained HTML page."""

from .build import FIGURE_FORMATS, ReportResult, build_report

__all__ = ["FIGURE_FORMATS", "ReportResult", "build_report"]
