"""Shared test settings."""
import os

import pytest
import torch

from concept2robot.sim.world import World


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread():
    """One intra-op thread (C2R_TEST_THREADS overrides): on a shared 2-core machine oversubscribed
    OpenMP threads made the network tests up to 15x slower in measurements."""
    old = torch.get_num_threads()
    torch.set_num_threads(int(os.environ.get("C2R_TEST_THREADS", "1")))
    yield
    torch.set_num_threads(old)


@pytest.fixture(scope="module")
def world():
    """One physics client per test module, shared by its tasks (resets make them independent)."""
    w = World()
    yield w
    w.close()
