"""Exports of tillvib's results to pandas and xarray, both optional dependencies
(the extras ``tillvib[pandas]`` and ``tillvib[xarray]``): the one way a result's
``to_pandas()`` and ``to_xarray()`` import them, failing with the extra to install.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["require"]


def require(module: str, caller: str, extra: str) -> Any:
    """``import module``, or an :class:`ImportError` saying that ``caller`` needs it and
    which extra of tillvib installs it."""
    try:
        return importlib.import_module(module)
    except ImportError as err:
        raise ImportError(
            f"{caller} needs {module}, an optional dependency: pip install 'tillvib[{extra}]'",
            name=module,
        ) from err
