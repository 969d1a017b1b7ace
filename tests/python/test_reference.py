"""Whole runs on the committed fixtures against their frozen reference results
(tests/reference/*.json, tolerances and regeneration in tests/reference/reference.py); the
coupled case is compared in test_couple_cli.py, on the one-way run made there."""
import pytest

import reference
from conftest import BIN


@pytest.mark.parametrize("name", ["network_poly500", "network_mono500", "dry_poly500", "dry_mono500"])
def test_run_equals_its_frozen_reference(name, tmp_path):
    bad = reference.compare(name, reference.CASES[name](BIN, tmp_path))
    assert not bad, "\n".join(bad)


def test_capillary_forces_equal_their_frozen_reference(tmp_path):
    ids = reference.load("forces_poly500")["quantities"]["force_particle_ids"]["value"]
    bad = reference.compare("forces_poly500", reference.forces_case(BIN, tmp_path, ids=ids))
    assert not bad, "\n".join(bad)


def test_the_comparison_fails_a_two_percent_shift(tmp_path):
    """The issue's example: every drying time 2 % longer must fail; a change at the last
    bits must not."""
    got = {q: v["value"] for q, v in reference.load("dry_poly500")["quantities"].items()}
    assert reference.compare("dry_poly500", got) == []
    nudged = dict(got, total_drying_time_s=got["total_drying_time_s"] * (1 + 1e-13))
    assert reference.compare("dry_poly500", nudged) == []
    shifted = dict(got, total_drying_time_s=got["total_drying_time_s"] * 1.02,
                   time_at_saturation_s=[t * 1.02 for t in got["time_at_saturation_s"]])
    bad = reference.compare("dry_poly500", shifted)
    assert len(bad) == 2 and bad[0].startswith("time_at_saturation_s") and bad[1].startswith("total_drying_time_s")
    swapped = dict(got, first_emptied_pores=got["first_emptied_pores"][1::-1] + got["first_emptied_pores"][2:])
    assert reference.compare("dry_poly500", swapped)[0].startswith("first_emptied_pores: ")
