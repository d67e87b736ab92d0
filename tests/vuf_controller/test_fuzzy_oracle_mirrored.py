"""FC2 with the 'mirrored' rule base (the default) against scikit-fuzzy 0.5.0 (installed), 10,000 seeded inputs.

The test bodies live in vuf_fc2_oracle.py (shared with the other rule base's file); the
skfuzzy references are computed once, by the module-scope fixture below.
"""
import pytest

from vuf_fc2_oracle import (  # noqa: F401  (collected here)
    test_fast_path_equals_general_engine, test_fc2_equals_skfuzzy_on_10000_inputs,
    test_lowlevel_reference_equals_control_api, test_no_rule_fires_gives_zero,
    test_scaled_universes_match_skfuzzy_directly, make_case, pytestmark)


@pytest.fixture(scope="module")
def case():
    return make_case('mirrored', seed=13)
