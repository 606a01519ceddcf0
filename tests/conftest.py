"""Settings for the whole suite.

Hypothesis runs derandomised: its examples come from a fixed seed, no example database is read
or written, and there is no deadline (compiled kernels load on first use; a loaded machine is
slow).  So a run of the suite is the same run every time.  ``HYPOTHESIS_PROFILE=explore`` draws
fresh random examples instead, for a search outside CI (a failure prints the seed to replay).
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile("slampilot", derandomize=True, database=None, deadline=None,
                          print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("explore", derandomize=False, database=None, deadline=None,
                          print_blob=True, max_examples=1000,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "slampilot"))
