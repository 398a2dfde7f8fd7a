"""`import pafart_tools` stays light: the heavy libraries load only when their module is used."""

from __future__ import annotations

import subprocess
import sys

HEAVY = ("numba", "matplotlib", "pandas", "click", "shapely")


def test_import_loads_no_heavy_library() -> None:
    code = (
        "import sys, pafart_tools; "
        f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_lazy_entry_point_resolves() -> None:
    import pafart_tools

    assert pafart_tools.PAFARTNA(rho=0.5).n_categories == 0
