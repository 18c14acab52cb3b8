"""One self-contained HTML page per results folder: runs, campaigns, studies, validations.

`write_report(DIR)` (and `smc-pin report DIR`) finds the page kind from the files in `DIR`
(`KINDS`, each a `ReportKind`) and writes `DIR/report.html`: no server, no network, figures
inline. docs/report.md describes each page and how to add a kind.
"""

from smc_pin.report.base import ReportKind, read_json
from smc_pin.report.campaign import CampaignReport
from smc_pin.report.identification import IdentificationReport
from smc_pin.report.page import (
    REPORT_NAME,
    ReportPage,
    Section,
    Target,
    figure_html,
    image_html,
    table_html,
)
from smc_pin.report.run import RunReport
from smc_pin.report.study import StudyReport
from smc_pin.report.validation import ValidationReport
from smc_pin.report.write import KINDS, detect_kind, kind_named, write_report

__all__ = [
    "KINDS",
    "REPORT_NAME",
    "CampaignReport",
    "IdentificationReport",
    "ReportKind",
    "ReportPage",
    "RunReport",
    "Section",
    "StudyReport",
    "Target",
    "ValidationReport",
    "detect_kind",
    "figure_html",
    "image_html",
    "kind_named",
    "read_json",
    "table_html",
    "write_report",
]
