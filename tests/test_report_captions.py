"""Every caption of the Snakemake report is valid reStructuredText: a stray ``|word|`` (a
substitution) or a broken table shows as "System Message: ERROR" in the report itself."""

from __future__ import annotations

import io
import re
from pathlib import Path

import docutils.core
import pytest

CAPTIONS = sorted((Path(__file__).resolve().parents[1] / "workflow" / "report").glob("*.rst"))


@pytest.mark.parametrize("caption", CAPTIONS, ids=lambda path: path.name)
def test_a_caption_renders_without_a_docutils_message(caption):
    # Snakemake fills the Jinja fields before docutils reads the caption
    text = re.sub(r"\{%.*?%\}", "", re.sub(r"\{\{.*?\}\}", "entry", caption.read_text()))
    assert _messages(text) == ""


def test_the_substitution_that_once_broke_a_caption_would_be_caught():
    assert "Undefined substitution" in _messages("sd e·|measured|/√3")


def _messages(text: str) -> str:
    """What docutils says (warnings and errors) while rendering ``text`` to HTML."""
    messages = io.StringIO()
    docutils.core.publish_string(text, writer="html", settings_overrides={
        "report_level": 2, "halt_level": 5, "warning_stream": messages})
    return messages.getvalue()
