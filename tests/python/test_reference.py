"""Whole runs on the committed fixtures against their frozen reference results: one case per
file in tests/reference/cases (definition, values, tolerances, when they were generated;
regeneration in tests/reference/reference.py). The coupled cases are compared in
test_couple_cli.py, on the runs made there."""
import pytest

import reference
from conftest import BIN

RUN_HERE = [n for n in reference.names() if reference.load(n)["kind"] in ("network", "dry", "forces")]


def test_every_solver_mode_and_physics_option_has_a_case():
    """A mode or physics term without a frozen case could change unnoticed."""
    have = set(reference.names())
    want = {"dry_poly500", "dry_poly500_reference", "dry_poly500_batched", "dry_poly500_local",
            "dry_poly500_compensated", "dry_poly500_compensated_amg", "dry_poly500_heat", "dry_poly500_viscosity",
            "dry_poly500_kelvin", "dry_poly500_gravity", "dry_poly500_meniscus_throat", "dry_poly500_column",
            "dry_poly500_msp", "forces_poly500", "couple_one_way_poly300", "couple_two_way_poly300"}
    assert want <= have, sorted(want - have)
    for n in have:
        case = reference.load(n)
        assert case["frozen"]["commit"] and case["frozen"]["date"], n
        assert set(case["frozen"]["values"]) == set(case["frozen"]["tolerance"]), n


@pytest.mark.parametrize("name", RUN_HERE)
def test_run_equals_its_frozen_reference(name, tmp_path):
    bad = reference.compare(name, reference.compute(BIN, reference.load(name), tmp_path))
    assert not bad, "\n".join(bad)


def test_the_comparison_fails_a_two_percent_shift():
    """Every drying time 2 % longer must fail; a change at the last bits must not."""
    got = dict(reference.load("dry_poly500")["frozen"]["values"])
    assert reference.compare("dry_poly500", got) == []
    nudged = dict(got, total_drying_time_s=got["total_drying_time_s"] * (1 + 1e-13))
    assert reference.compare("dry_poly500", nudged) == []
    shifted = dict(got, total_drying_time_s=got["total_drying_time_s"] * 1.02,
                   time_at_saturation_s=[t * 1.02 for t in got["time_at_saturation_s"]])
    bad = reference.compare("dry_poly500", shifted)
    assert len(bad) == 2 and bad[0].startswith("time_at_saturation_s") and bad[1].startswith("total_drying_time_s")
    swapped = dict(got, first_emptied_pores=got["first_emptied_pores"][1::-1] + got["first_emptied_pores"][2:])
    assert reference.compare("dry_poly500", swapped)[0].startswith("first_emptied_pores: ")


def test_the_modes_and_terms_are_distinct_runs():
    """A case whose config were silently ignored would freeze the exact run twice: every dry
    case of poly500 differs from the exact one in its drying time or its sequence."""
    base = reference.load("dry_poly500")["frozen"]["values"]
    for n in RUN_HERE:
        if not n.startswith("dry_poly500_") or n == "dry_poly500_reference":
            continue
        v = reference.load(n)["frozen"]["values"]
        assert (v["total_drying_time_s"] != base["total_drying_time_s"]
                or v["first_emptied_pores"] != base["first_emptied_pores"]), n
