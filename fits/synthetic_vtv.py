"""Writes fits/synthetic-vtv/, the labelled synthetic vehicle-to-vehicle test of the
``synthetic-vtv`` fit case: the 2D contour model's head-on impact of a 1500 kg car at 50 km/h
into a 1100 kg car at rest (``tests/test_pair_contour.py`` makes the same run and checks it),
written as an EV5 test by the tests' EV5 writer.

Run from the repository root: python fits/synthetic_vtv.py
"""

import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

from test_pair_contour import contour_run, write_contour_test  # noqa: E402

if __name__ == "__main__":
    folder = HERE / "synthetic-vtv"
    shutil.rmtree(folder, ignore_errors=True)
    write_contour_test(folder, contour_run(rear_end=False), rear_end=False, axis_b="XG")
    print(f"wrote {folder}")
