"""mkdocs hooks of zerog's documentation site (mkdocs.yml: ``hooks``).

- ``cli.md`` is generated from the ``zerog`` command's click tree (typer builds it): every command and
  sub-command, its usage, its help text and every option with its default;
- ``api/*.md`` are generated: one page per public module, one mkdocstrings entry per name of its ``__all__``;
- every page under ``tutorials/`` is executed as a Jupyter notebook (nbclient, a fresh ipykernel per page, in a
  temporary folder of its own): each ```python block is a cell, and the cell's outputs (printed text, tables,
  the HTML summaries of zerog's results, figures) are written into the page below it. A cell that raises fails
  the build, as a broken link does under ``mkdocs build --strict``.

zerog's docstrings are numpy-style prose with doctests and unit notes inside their sections, and griffe's
numpy parser reports each line it cannot read as a section item ("Could not parse line", "No types or
annotations", "does not appear in the function signature") as a warning: those are lowered to INFO here
(:class:`DocstringStyleNotes`), so that strict mode fails on what it is for: a broken reference or link, a
missing page, a tutorial that raises.
"""

from __future__ import annotations

import base64
import html
import logging
import os
import re
import tempfile
from pathlib import Path

#: the public modules whose __all__ the API reference lists: (module, page, title)
API_MODULES = [
    ("zerog", "api/zerog.md", "zerog"),
    ("zerog.simulate", "api/simulate.md", "zerog.simulate"),
    ("zerog.dynamics", "api/dynamics.md", "zerog.dynamics"),
    ("zerog.fields", "api/fields.md", "zerog.fields"),
    ("zerog.kinematics", "api/kinematics.md", "zerog.kinematics"),
    ("zerog.trajectory", "api/trajectory.md", "zerog.trajectory"),
    ("zerog.arms", "api/arms.md", "zerog.arms"),
    ("zerog.rig", "api/rig.md", "zerog.rig"),
    ("zerog.scenario", "api/scenario.md", "zerog.scenario"),
    ("zerog.job", "api/job.md", "zerog.job"),
    ("zerog.compare", "api/compare.md", "zerog.compare"),
    ("zerog.checks", "api/checks.md", "zerog.checks"),
    ("zerog.crosscheck", "api/crosscheck.md", "zerog.crosscheck"),
    ("zerog.export", "api/export.md", "zerog.export"),
    ("zerog.study", "api/study.md", "zerog.study"),
    ("zerog.study.results", "api/study-results.md", "zerog.study.results"),
    ("zerog.groundtest", "api/groundtest.md", "zerog.groundtest"),
    ("zerog.tables", "api/tables.md", "zerog.tables"),
    ("zerog.errors", "api/errors.md", "zerog.errors"),
]


class DocstringStyleNotes(logging.Filter):
    """Lower griffe's numpy-style parsing notes to INFO (see the module docstring); every other record passes."""

    NOTES = ("Could not parse line", "No types or annotations for", "does not appear in the function signature",
             "Failed to get 'name: description' pair", "Empty parameters section", "Confusing indentation")

    def filter(self, record):
        if record.levelno == logging.WARNING and any(n in record.getMessage() for n in self.NOTES):
            record.levelno, record.levelname = logging.INFO, "INFO"
        return True


def on_startup(command, dirty):
    for name in ("griffe", "mkdocs.plugins.griffe"):
        logging.getLogger(name).addFilter(DocstringStyleNotes())


# ---------------------------------------------------------------------------------------------------------------------
# generated pages
# ---------------------------------------------------------------------------------------------------------------------

def api_page(module: str, title: str) -> str:
    import importlib

    mod = importlib.import_module(module)
    names = list(getattr(mod, "__all__", []))
    out = [f"# `{title}`", "", f"::: {module}", "    options:", "      members: false", "      show_root_heading: false",
           "      show_root_toc_entry: false", ""]
    for name in names:
        obj = getattr(mod, name)
        if isinstance(obj, type(mod)):  # a submodule listed in __all__ (zerog.simulate)
            out += [f"## `{module}.{name}`", "", f"See [`{obj.__name__}`]({_module_page(obj.__name__)}).", ""]
            continue
        ident = _home(mod, module, name)
        owner = _owner(ident, module)
        if owner is not None:  # documented on its own module's page: one heading (and anchor) per object
            out += [f"## `{module}.{name}`", "", f"See [`{ident}`]({owner}#{ident}).", ""]
            continue
        out += [f"::: {ident}", "    options:", "      heading_level: 2", ""]
    return "\n".join(out) + "\n"


def _owner(ident: str, module: str) -> str | None:
    """The page (relative to api/) of another public module that lists ``ident`` as one of its own names."""
    import importlib

    home, _, leaf = ident.rpartition(".")
    for m, page, _ in API_MODULES:
        if m != module and m == home and leaf in getattr(importlib.import_module(m), "__all__", ()):
            return page.split("/", 1)[1]
    return None


def _home(mod, module: str, name: str) -> str:
    """Where mkdocstrings finds ``module.name``: a package that loads its names on first use (PEP 562, its
    ``_LAZY`` map: name -> ".submodule" or (".submodule", attribute)) holds no static alias for the reader
    to follow, so its names are documented where they are defined."""
    import importlib.util

    where = getattr(mod, "_LAZY", {}).get(name)
    if where is None:
        return f"{module}.{name}"
    sub, attr = (where, name) if isinstance(where, str) else where
    home = importlib.util.resolve_name(sub, module)
    return home if attr is None else f"{home}.{attr}"


def _module_page(module: str) -> str:
    for m, page, _ in API_MODULES:
        if m == module:
            return page.split("/", 1)[1]
    return "zerog.md"


def _type_name(p) -> str:
    td = getattr(p, "type_descriptor", None)
    ann = getattr(td, "annotation", None)
    if ann is not None:
        return getattr(ann, "__name__", str(ann)).replace("typing.", "")
    t = getattr(p, "type", None)
    return getattr(t, "name", "").upper()


def _param_row(p) -> str:
    if p.param_type_name == "argument":
        name = f"`{(p.metavar or p.name).upper()}`"
    else:
        name = ", ".join(f"`{o}`" for o in (*p.opts, *p.secondary_opts))
    kind = "flag" if getattr(p, "is_flag", False) else _type_name(p)
    default = "" if p.default is None or p.default == () or (getattr(p, "is_flag", False) and not p.default) else \
        f"`{p.default}`"
    if p.required:
        default = "required"
    helptext = html.escape(getattr(p, "help", None) or "", quote=False).replace("|", "\\|").replace("\n", " ")
    return f"| {name} | {kind} | {default} | {helptext} |"


def cli_page() -> str:
    """The command-line reference: typer's command tree (typer carries its own copy of click, so the tree is walked
    by what its objects do: ``list_commands`` for a group, ``param_type_name`` for an argument)."""
    import typer

    from zerog.cli import app

    root = typer.main.get_command(app)
    out = ["# Command-line reference", "",
           "Generated from the `zerog` command itself (its click command tree) when the site is built: "
           "every command, its usage, its help and its options.", ""]

    def walk(cmd, path, parent_ctx):
        ctx = cmd.context_class(cmd, info_name=path[-1], parent=parent_ctx)
        full = " ".join(path)
        out.append(f"{'#' * min(len(path) + 1, 4)} `{full}`")
        out.append("")
        pieces = " ".join(cmd.collect_usage_pieces(ctx))
        out.extend(["```text", f"{full} {pieces}".rstrip(), "```", ""])
        if cmd.help:
            out.extend([_clean_help(cmd.help), ""])
        params = [p for p in cmd.get_params(ctx) if not getattr(p, "hidden", False)]
        if params:
            out.extend(["| argument / option | type | default | what |", "| --- | --- | --- | --- |"])
            out.extend([_param_row(p) for p in params])
            out.append("")
        if hasattr(cmd, "list_commands"):
            for name in cmd.list_commands(ctx):
                sub = cmd.get_command(ctx, name)
                if sub is not None and not sub.hidden:
                    walk(sub, [*path, name], ctx)

    walk(root, ["zerog"], None)
    return "\n".join(out) + "\n"


def _clean_help(text: str) -> str:
    text = html.escape(text.replace("\b\n", "").replace("\b", ""), quote=False)
    return re.sub(r"\n(?=\S)", "\n\n", text.strip()) if "\n\n" not in text else text.strip()


def on_files(files, config):
    from mkdocs.structure.files import File

    files.append(File.generated(config, "cli.md", content=cli_page()))
    for module, page, title in API_MODULES:
        files.append(File.generated(config, page, content=api_page(module, title)))
    return files


# ---------------------------------------------------------------------------------------------------------------------
# tutorials: executed notebooks, outputs embedded
# ---------------------------------------------------------------------------------------------------------------------

BLOCK = re.compile(r"^```python\n(.*?)^```\n", re.S | re.M)
FENCE = re.compile(r"^```(\w*)", re.M)


def tutorial_blocks(markdown: str) -> list[str]:
    """The ```python blocks of a tutorial, in order (every fence of a tutorial must be one: they all run)."""
    langs = FENCE.findall(markdown)[0::2]
    bad = [x or "(none)" for x in langs if x != "python"]
    if bad:
        from mkdocs.exceptions import PluginError

        raise PluginError(f"a tutorial holds code blocks of language {bad}; every block of a tutorial is run, so "
                          "each must be ```python (write files and run commands from Python)")
    return BLOCK.findall(markdown)


def execute(blocks: list[str], cwd: str, *, timeout: int = 1800):
    """Run the blocks as a notebook's cells in a fresh kernel; the executed notebook."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(b.rstrip("\n")) for b in blocks]
    client = NotebookClient(nb, timeout=timeout, kernel_name="python3", allow_errors=False,
                            resources={"metadata": {"path": cwd}})
    client.execute()
    return nb


def _render(outputs) -> str:
    parts = []
    for o in outputs:
        if o.output_type == "stream":
            text = o.text.rstrip("\n")
            if text:
                parts.append("```text\n" + text + "\n```")
        elif o.output_type in ("execute_result", "display_data"):
            data = o.data
            if "image/png" in data:
                parts.append(f'<img alt="figure" src="data:image/png;base64,{data["image/png"].strip()}"/>')
            elif "text/html" in data:
                parts.append('<div class="zerog-output">\n' + data["text/html"].strip() + "\n</div>")
            elif "text/plain" in data:
                parts.append("```text\n" + data["text/plain"].rstrip("\n") + "\n```")
    if not parts:
        return ""
    return "\n\n".join(parts)


def run_tutorial(markdown: str, name: str) -> str:
    """The tutorial with every block's outputs written below it."""
    blocks = tutorial_blocks(markdown)
    with tempfile.TemporaryDirectory(prefix=f"zerog-docs-{name}-") as cwd:
        nb = execute(blocks, cwd)
    pieces = iter(_render(c.outputs) for c in nb.cells)

    def repl(m):
        out = next(pieces)
        shown = m.group(0)
        return shown + ("\n" + _output_box(out) + "\n" if out else "")

    return BLOCK.sub(repl, markdown)


def _output_box(out: str) -> str:
    return '<div class="zerog-cell-output" markdown>\n\n' + out + "\n\n</div>\n"


def on_page_markdown(markdown, page, config, files):
    if page.file.src_uri.startswith("tutorials/") and os.environ.get("ZEROG_DOCS_EXECUTE", "1") != "0":
        return run_tutorial(markdown, Path(page.file.src_uri).stem)
    return markdown


__all__ = ["on_files", "on_page_markdown", "cli_page", "api_page", "run_tutorial", "tutorial_blocks", "html"]
