"""The repository carries everything its suite and its package read: nothing outside it.

A fresh clone on a new machine has no sibling ``shared`` folder beside it; a test or a
module that read from there would skip (or fail) on that machine only.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# a path that climbs out of the repository into a sibling "shared" folder
OUTSIDE = re.compile(r"""(\.\.""" r"""/shared|parents?\[\d\]\s*/\s*["']\.\.["']"""
                     r"""|parent\s*/\s*["']shared["']|["']\.\.["']\s*/\s*["']shared["'])""")


def _python_files():
    for top in ("src", "tests", "benchmarks"):
        yield from (p for p in (ROOT / top).rglob("*.py") if p != Path(__file__).resolve())


def test_no_code_reads_outside_the_repository():
    hits = []
    for path in _python_files():
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if OUTSIDE.search(line) and not line.lstrip().startswith("#"):
                hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not hits, "reads outside the repository:\n" + "\n".join(hits)


def test_reference_data_is_in_the_repository():
    import json

    data = json.loads((ROOT / "tests" / "data" / "chung_ooi_reference.json").read_text())
    assert data  # the published Chung & Ooi values
    sums = (ROOT / "tests" / "data" / "paper_tables.sha256").read_text().split()
    names = sums[1::2]
    assert len(names) == 9 and all((ROOT / "src/plugdem/data/paper" / n).is_file()
                                   for n in names)
