"""The docs cover the code: every env kwarg, info key and CLI flag is documented at its one
source and appears on the generated pages; every page renders; the README stays short.

Reads the generator's output and the pages' Markdown (``docs/tables.py``); MkDocs is
not needed (``make docs`` runs the full build with --strict).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import re
import sys
from pathlib import Path

import pytest

from husky_gym.envs import ENV_IDS, LATEST_IDS
from husky_gym.envs.config import EnvConfig
from husky_gym.envs.task import FAILURES, INFO_DOCS, INFO_KEYS, REWARD_TERMS

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


def _load_tables():
    """docs/tables.py, the generator of the pages' tables, as a module."""
    spec = importlib.util.spec_from_file_location("husky_docs_tables", DOCS / "tables.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


docs_tables = _load_tables()
PAGES = sorted(DOCS.rglob("*.md"))
FIELDS = [f.name for f in dataclasses.fields(EnvConfig)]


def _page(relative: str) -> str:
    return (DOCS / relative).read_text()


def _rendered(relative: str) -> str:
    return docs_tables.render(_page(relative))


def _row_names(table: str) -> set[str]:
    """The first cell of each row of the Markdown tables in ``table``, backticks stripped."""
    return {m.group(1) for m in re.finditer(r"^\| `([^`]+)`", table, re.MULTILINE)}


def test_nothing_is_undocumented() -> None:
    assert docs_tables.undocumented() == []


@pytest.mark.parametrize("name", FIELDS)
def test_every_env_kwarg_has_a_docstring(name: str) -> None:
    assert docs_tables.field_docs()[name], (
        f"EnvConfig.{name} has no docstring: add a string literal right below the field "
        "(husky_gym/envs/config.py); the docs' argument tables are generated from it")


def test_a_field_without_a_docstring_is_caught() -> None:
    @dataclasses.dataclass
    class Config:
        documented: int = 1
        """What it is."""
        bare: int = 2

    assert docs_tables.field_docs(Config) == {"documented": "What it is.", "bare": ""}


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_each_id_has_a_page_with_every_kwarg(env_id: str) -> None:
    relative = f"environments/{env_id}.md"
    assert (DOCS / relative).is_file(), f"no docs page for {env_id}: add docs/{relative}"
    assert ("env-spec", [env_id]) in docs_tables.markers(_page(relative))
    page = _rendered(relative)
    assert set(FIELDS) <= _row_names(page), set(FIELDS) - _row_names(page)
    for section in ("## Action space", "## Observation space", "## Reward", "## Termination",
                    "## Arguments", "## Version history"):
        assert section in page, (env_id, section)
    assert f"environments/{env_id}.md" in (ROOT / "mkdocs.yml").read_text(), \
        f"{env_id}'s page is not in mkdocs.yml's nav"


def test_the_info_table_lists_every_info_key() -> None:
    assert set(INFO_DOCS) == set(INFO_KEYS)
    page = _rendered("environments/index.md")
    assert set(INFO_KEYS) <= _row_names(page), set(INFO_KEYS) - _row_names(page)
    assert set(REWARD_TERMS) <= _row_names(page) and set(FAILURES) <= _row_names(page)


@pytest.mark.parametrize("prog", ["train", "evaluate"])
def test_every_cli_flag_is_on_the_training_page(prog: str) -> None:
    parser = docs_tables.parsers()[prog]
    page = _rendered("training.md")
    for action in docs_tables.flags(parser):
        assert (action.help or "").strip(), f"{prog}.py {action.option_strings}: no help text"
        for option in action.option_strings:
            assert f"`{option}`" in page, f"{prog}.py {option} is not on docs/training.md"


def test_every_page_renders_and_every_marker_is_known() -> None:
    for path in PAGES:
        text = path.read_text()
        for name, _ in docs_tables.markers(text):
            assert name in docs_tables.TABLES, (path, name)
        docs_tables.render(text)  # raises on a bad marker or a missing doc


def test_an_unknown_marker_fails() -> None:
    with pytest.raises(ValueError, match="unknown husky-gym docs marker"):
        docs_tables.render("<!-- husky-gym: no-such-table -->")


def test_every_subpackage_is_in_the_api_reference() -> None:
    packages = {".".join(p.parent.relative_to(ROOT).parts)
                for p in (ROOT / "husky_gym").rglob("__init__.py")}
    referenced = {args[0] for path in (DOCS / "reference").glob("*.md")
                  for name, args in docs_tables.markers(path.read_text()) if name == "api"}
    assert packages <= referenced, packages - referenced


def test_every_page_is_in_the_nav() -> None:
    nav = (ROOT / "mkdocs.yml").read_text()
    for path in PAGES:
        assert path.relative_to(DOCS).as_posix() in nav, f"{path} is not in mkdocs.yml's nav"


def test_the_readme_is_short_and_its_links_resolve() -> None:
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    for env_id in LATEST_IDS:
        assert f"`{env_id}`" in readme, env_id
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", readme):
        if not target.startswith("http"):
            assert (ROOT / target).exists(), f"README links to missing {target}"
