"""Figures (matplotlib), the self-contained HTML report (Jinja2) and its provenance.

Importing this package does not import matplotlib; the figures module does.
:class:`StudyReport` adds a lab's own sections (text, table, figure, HTML).
"""

from phri_analysis.report.builder import Section, StudyReport
from phri_analysis.report.provenance import (
    InputFile,
    Provenance,
    collect_provenance,
    sha256_file,
)

__all__ = [
    "InputFile",
    "Provenance",
    "Section",
    "StudyReport",
    "collect_provenance",
    "sha256_file",
]
