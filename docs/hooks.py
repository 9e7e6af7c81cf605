"""MkDocs hook: replace the ``<!-- husky-gym: ... -->`` markers with generated tables.

The tables come from ``docs/tables.py`` (EnvConfig's field docstrings, the observation
layout, the info docs, the argument parsers), so the docs cannot drift from the code.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # docs/tables.py beside this hook

from tables import render  # noqa: E402


def on_page_markdown(markdown, page, config, files):  # noqa: ARG001 (MkDocs' signature)
    try:
        return render(markdown)
    except ValueError as err:
        raise ValueError(f"{page.file.src_uri}: {err}") from err
