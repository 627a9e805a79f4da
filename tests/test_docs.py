"""The worked example of docs/custom-controllers.md: its ```python blocks, run in order as one script from
another folder, work as they stand (and print what the text says)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parent.parent / "docs" / "custom-controllers.md"


def test_custom_controller_doc_runs_as_one_script_from_any_folder(tmp_path: Path) -> None:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    assert len(blocks) >= 4  # the law, the configuration, the run, the NumPy twin
    script = tmp_path / "computed_torque_example.py"
    script.write_text("\n".join(blocks), encoding="utf-8")
    out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-2000:]
    lines = out.stdout.strip().splitlines()
    status, rmse = lines[0].split()
    assert status == "ok" and float(rmse) < 1e-6  # "ok, ~1e-9 rad"
    assert float(lines[-1]) < 1e-12  # the NumPy twin agrees with the compiled law
    assert (tmp_path / "computed_torque_errors.png").stat().st_size > 10_000
