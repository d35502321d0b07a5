"""The documentation site's generated parts, without building it (the strict build with the tutorials executed
is `make docs`, run by CI after `make test`: .ci/run).

- the CLI page lists every command of the click tree typer builds, with every option of each;
- the API pages hold one mkdocstrings entry per name of zerog's and each public module's ``__all__``;
- every code block of a tutorial is a ```python block (all of them run in the build);
- mkdocs.yml's navigation names every page the hook generates and every page in docs/.
"""

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def hooks():
    spec = importlib.util.spec_from_file_location("zerog_mkdocs_hooks", ROOT / "tools" / "mkdocs_hooks.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_cli_page_lists_every_command_and_option(hooks):
    import typer

    from zerog.cli import app

    page = hooks.cli_page()
    root = typer.main.get_command(app)
    seen = 0

    def walk(cmd, path, parent):
        nonlocal seen
        ctx = cmd.context_class(cmd, info_name=path[-1], parent=parent)  # typer's own click
        assert f"`{' '.join(path)}`" in page, path
        for p in cmd.get_params(ctx):
            if p.param_type_name == "option" and not p.hidden:
                assert f"`{p.opts[0]}`" in page, (path, p.opts)
        seen += 1
        if hasattr(cmd, "list_commands"):
            for name in cmd.list_commands(ctx):
                walk(cmd.get_command(ctx, name), [*path, name], ctx)

    walk(root, ["zerog"], None)
    assert seen >= 10  # run, check, scenarios, rig size, arms, show, export, analyse, excite, study ...


def _resolve(path: str):
    """The object a mkdocstrings identifier names: attributes from the top package down (a package's name
    shadows a same-named submodule, as ``zerog.arms.puma560`` the function), importing where needed."""
    import importlib

    parts = path.split(".")
    obj = importlib.import_module(parts[0])
    for k, a in enumerate(parts[1:], start=1):
        try:
            obj = getattr(obj, a)
        except AttributeError:
            obj = importlib.import_module(".".join(parts[:k + 1]))
    return obj


def test_api_pages_list_every_public_name(hooks):
    """Every name of every public module's __all__ has an entry on its page that names that very object (a
    package that loads its names on first use is documented where each name is defined)."""
    import importlib

    for module, _, _ in hooks.API_MODULES:
        page = hooks.api_page(module, module)
        entries = [line[4:] for line in page.splitlines() if line.startswith("::: ")]
        entries += re.findall(r"See \[`([\w.]+)`\]\(\S+#\1\)", page)  # documented on their own module's page
        found = {id(_resolve(e)) for e in entries}
        mod = importlib.import_module(module)
        for name in mod.__all__:
            obj = getattr(mod, name)
            if isinstance(obj, type(mod)):  # a submodule: a link to its own page
                assert f"`{module}.{name}`" in page, (module, name)
            elif isinstance(obj, (type, type(len), type(_resolve))) or callable(obj):
                assert id(obj) in found, (module, name)
            else:  # a constant: its entry names where it is defined
                assert any(e.endswith(f".{name}") for e in entries), (module, name)


def test_tutorials_hold_only_python_blocks(hooks):
    pages = sorted((ROOT / "docs" / "tutorials").glob("*.md"))
    assert [p.stem for p in pages] == ["ground-test", "own-arm-rig", "paper", "study"]
    for p in pages:
        blocks = hooks.tutorial_blocks(p.read_text(encoding="utf-8"))
        assert len(blocks) >= 4, p.name
    from mkdocs.exceptions import PluginError

    with pytest.raises(PluginError, match="every block of a tutorial is run"):
        hooks.tutorial_blocks("```python\nx = 1\n```\n\n```sh\nzerog run\n```\n")


def test_navigation_names_every_page(hooks):
    import yaml

    text = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    conf = yaml.load(text, Loader=yaml.BaseLoader)  # plain text values: no tags are constructed

    def pages(nav):
        for item in nav:
            for v in item.values():
                yield from (pages(v) if isinstance(v, list) else [v])

    named = set(pages(conf["nav"]))
    generated = {"cli.md"} | {page for _, page, _ in hooks.API_MODULES}
    written = {str(p.relative_to(ROOT / "docs")) for p in (ROOT / "docs").rglob("*.md")}
    assert named == generated | written
