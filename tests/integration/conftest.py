import pytest

from rosutil import Probe


@pytest.fixture
def probe():
    p = Probe()
    try:
        yield p
    finally:
        p.close()
