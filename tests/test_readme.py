"""The README's Python example runs as printed."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    assert blocks, "README has no Python example"
    namespace: dict = {}
    exec(compile(blocks[0], str(README), "exec"), namespace)
    assert namespace["pulses"].shape == (1000, 1501)
    assert float(namespace["dX_dbeta"]) < 0  # a fuller pulse (larger β) crushes less


def test_readme_contour_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    block = next(b for b in blocks if "jaxcrash.contour" in b)
    namespace: dict = {}
    exec(compile(block, str(README), "exec"), namespace)
    run = namespace["run"]
    # Equal masses, no tyres: equal and opposite ΔV (momentum), and a real crash (> 20 km/h).
    assert abs(float(run.delta_v[0, 0] + run.delta_v[1, 0])) < 1e-9
    assert -float(run.delta_v[0, 0]) > 20 / 3.6


def test_readme_pair_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    block = next(b for b in blocks if "jaxcrash import pair" in b)
    namespace: dict = {}
    exec(compile(block, str(README), "exec"), namespace)
    found = namespace["found"]
    # Momentum: 1800 kg·ΔV_A + 1100 kg·ΔV_B = 0; a plausible pair restitution.
    assert abs(1800.0 * float(found["delta_v_a"]) + 1100.0 * float(found["delta_v_b"])) < 1e-8
    assert 0.0 < float(found["restitution"]) < 1.0 and float(found["mutual_crush"]) > 0.0
