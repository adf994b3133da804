"""hand/{side}/state says when it is not a measurement (shadow-sim), and an older state is refused."""

from __future__ import annotations

import msgpack
import pytest

from cdf_fabric import messages as m
from cdf_fabric.errors import MessageError
from cdf_fabric.schema import decode


def _state(**kw) -> m.HandState:
    return m.HandState(hand="ry-h2", position=[0.0] * 6, velocity=[0.0] * 6, status=[0] * 6, pressure=[0] * 6, **kw)


def test_simulated_flag_round_trips_and_defaults_to_measured():
    assert decode(m.HandState, _state(simulated=True).encode()).simulated is True
    assert decode(m.HandState, _state().encode()).simulated is False
    assert m.HandState.VERSION == 3


@pytest.mark.parametrize("old", [1, 2])
def test_an_older_state_is_refused(old):
    payload = msgpack.unpackb(_state().encode())
    payload["v"] = old
    payload.pop("simulated", None)
    with pytest.raises(MessageError) as err:
        decode(m.HandState, msgpack.packb(payload))
    assert err.value.reason == "version"
