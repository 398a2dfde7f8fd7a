"""Reports: figures (matplotlib, headless) and a self-contained HTML page."""

from .build import ReportResult, build_report, comparison_table, save_table

__all__ = ["ReportResult", "build_report", "comparison_table", "save_table"]
