"""The README's Python API example runs and its estimate agrees with its exact gradient."""

import re
from pathlib import Path

import numpy as np


def test_readme_python_example_runs():
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    api = next(block for block in re.findall(r"```python\n(.*?)```", text, re.S) if "pglab.estimate(" in block)
    code = api.replace("print(", "_shown = (")
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    est, g = scope["est"], scope["g"].numpy()
    G = est.g.numpy()
    se = G.std(0, ddof=1) / np.sqrt(len(G))
    assert np.all(np.abs(G.mean(0) - g) <= 4.5 * se + 1e-12)  # 4.5 SE: Bonferroni-safe for 2 coordinates
