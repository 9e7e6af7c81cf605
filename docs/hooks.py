"""MkDocs hook: replace the ``<!-- husky-gym: ... -->`` markers with generated tables.

The tables come from ``husky_gym.docs_tables`` (EnvConfig's field docstrings, the observation
layout, the info docs, the argument parsers), so the docs cannot drift from the code.
"""

from husky_gym.docs_tables import render


def on_page_markdown(markdown, page, config, files):  # noqa: ARG001 (MkDocs' signature)
    try:
        return render(markdown)
    except ValueError as err:
        raise ValueError(f"{page.file.src_uri}: {err}") from err
