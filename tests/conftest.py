"""Hypothesis profiles for the property tests (tests/test_property.py).

``ci`` (the default): a bounded budget, well under a minute for the whole file.
``long``: by hand, ``HYPOTHESIS_PROFILE=long pytest -m property`` (about 50x the examples).
"""

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci", max_examples=60, deadline=None, derandomize=True, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
settings.register_profile(
    "long", max_examples=3000, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
