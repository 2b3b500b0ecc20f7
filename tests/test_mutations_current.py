"""The mutation check (benchmarks/mutations.py) stays runnable: every mutation's line occurs exactly
once in its file and every mapped test exists. A refactor that moves a mutated line makes that
mutation an "error" in the next full run, and until then the line it guarded goes unchecked (five
did in session 9); this catches it in the suite, at the commit that moves the line, in well under
a second (files are read, nothing is run)."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("mutations", ROOT / "benchmarks" / "mutations.py")
mutations = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mutations)


@pytest.mark.parametrize("mut", mutations.MUTATIONS, ids=[m[0] for m in mutations.MUTATIONS])
def test_mutation_line_occurs_once_and_its_tests_exist(mut):
    mid, rel, old, new, tests, _ = mut
    text = (ROOT / rel).read_text()
    assert text.count(old) == 1, f"{mid}: the mutated line occurs {text.count(old)} times in {rel}: bring it up to date"
    assert new != old and tests
    for t in tests:
        path, _, name = t.partition("::")
        assert (ROOT / path).is_file(), f"{mid}: no test file {path}"
        if name:
            assert re.search(rf"^def {re.escape(name.split('[')[0])}\(", (ROOT / path).read_text(), re.M), \
                f"{mid}: no test {name} in {path}"


def test_mutation_ids_unique():
    ids = [m[0] for m in mutations.MUTATIONS]
    assert len(ids) == len(set(ids))
