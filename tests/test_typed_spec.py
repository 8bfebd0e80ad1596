"""Issue 40.3: one typed path. A drop's precision and backend are checked at construction and held as enums
(spelled as before, so no stored key changes); the command line's choices come from the registries."""
from __future__ import annotations

import pytest

from solvers.__main__ import build_parser
from solvers.ensemble import DropSpec, Store
from solvers.ensemble.record import DropRecord
from solvers.ensemble.store import is_store
from solvers.mobility import BACKENDS, PRECISIONS, Backend, Precision
from solvers.paths import committed
from solvers.scene import Scene
from solvers.validation import InputError


@pytest.mark.parametrize("field, value", [("precision", "float32"), ("backend", "gpu"), ("precision", None)])
def test_a_bad_value_fails_at_construction_naming_it(field, value):
    with pytest.raises(InputError, match=f"{field} must be one of"):
        DropSpec(Scene(10, 2, 0, 1), **{field: value})


def test_values_are_held_typed_and_keyed_as_before():
    spec = DropSpec(Scene(10, 2, 0, 1), precision="mixed", backend="cpu")
    assert spec.precision is Precision.MIXED and spec.backend is Backend.CPU
    assert spec.settings()["precision"] == "mixed" and "backend" not in spec.settings()
    assert spec == DropSpec(Scene(10, 2, 0, 1), precision=Precision.MIXED)


def test_the_command_lines_choices_are_the_registries():
    import argparse

    def options(parser):
        return {a.option_strings[0]: a for a in parser._actions if a.option_strings}

    sub = next(a for a in build_parser()._actions if a.dest == "command").choices
    studies = next(a for a in sub["study"]._actions if isinstance(a, argparse._SubParsersAction)).choices
    for parser in (sub["tables"], studies["large-n"]):  # open to plugins: the registered names in the help
        backend = options(parser)["--backend"]
        assert backend.choices is None and all(name in backend.help for name in BACKENDS)
    assert tuple(options(sub["tables"])["--precision"].choices) == PRECISIONS


def _stores():
    root = committed("results")
    return sorted(p.parent for p in root.rglob("*") if p.name in ("drops", "records.parquet") and is_store(p.parent))


@pytest.mark.slow
def test_every_stored_drops_key_is_its_settings_key():
    """Every committed record rebuilds its spec, whose key (a hash of its settings) is the stored key."""
    stores = _stores()
    assert len(stores) >= 30
    checked = 0
    for root in stores:
        for stored in Store(root).stored():
            rec = DropRecord.from_json(stored)
            assert DropSpec.from_record(rec).key == rec.key, (root, rec.key)  # from_record also refuses a mismatch
            checked += 1
    assert checked > 14000  # every committed record (14,456 when written; stores only grow)
