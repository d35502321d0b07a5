"""Code text shared by the kernel generators: block length, the branch-free sin/cos kernel."""

from pathlib import Path

__all__ = ["BLOCK", "BIG_ANGLE", "SINCOS"]

#: Per-sample block length of the generated kernels.
BLOCK = 128
#: Beyond this |angle| (rad) a block falls back to math.sin / math.cos.
BIG_ANGLE = 1.0e5


def _sincos_text() -> str:
    """The source of :func:`zerog.dynamics._sincos._sincos`, from its decorator to the end of its file."""
    text = (Path(__file__).with_name("_sincos.py")).read_text(encoding="utf-8")
    return text[text.index("@njit(cache=_CACHE"):]


#: The sin/cos kernel's source for generated modules (which define ``_CACHE`` and import math and njit).
SINCOS = "\n" + _sincos_text()
