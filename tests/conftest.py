"""Shared fixtures: tests run on the CPU always, and on cuda:0 too where a GPU is present."""

import pytest
import warp as wp


def _devices() -> list[str]:
    return ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])


@pytest.fixture(params=_devices())
def device(request):
    yield request.param
