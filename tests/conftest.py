import warnings

import pytest
import torch as th

# The networks are tiny: one thread is faster and keeps runs reproducible.
th.set_num_threads(1)
warnings.filterwarnings("ignore", message=".*is out of date.*")


@pytest.fixture(autouse=True)
def _seed_torch() -> None:
    th.manual_seed(0)
