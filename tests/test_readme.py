"""The README's Python example runs as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    assert blocks, "README has no python example"
    namespace: dict = {}
    exec(compile(blocks[0], str(README), "exec"), namespace)  # the README's own code, not data  # noqa: S102
    # what the example shows, not the physics (checked in the tests of each part): the shapes it promises
    assert namespace["T"].shape == (2, 4, 4) and namespace["tau"].shape == (2, 3) and namespace["tau_l"].shape == (2, 3)
    assert namespace["run"].budget.parts["cable_angle"].shape == (51, 3)


def test_readme_names_the_two_setup_commands():
    text = README.read_text(encoding="utf-8")
    assert "make run" in text and "make test" in text
