"""Malformed payloads sent over real Zenoh are counted as drops and never reach the handler."""

from __future__ import annotations

import math

import msgpack
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cdf_fabric.messages import GloveJoints
from cdf_fabric.pubsub import Latest, Publisher, Subscription
from cdf_fabric.streams import GLOVE_JOINTS

from .helpers.fabric import routed
from .helpers.wait import wait_until


def _valid_dict() -> dict:
    return GloveJoints(angles=[0.0] * 20, calib_hash="", seq=1, src_ns=1, pub_ns=1).to_dict()


def _bad_payloads():
    """Random bytes, wrong versions, NaN/inf, wrong lengths, wrong types."""
    def mutated(name, value):
        d = _valid_dict()
        d[name] = value
        return msgpack.packb(d)

    wrong_length = st.integers(0, 40).filter(lambda n: n != 20).map(lambda n: mutated("angles", [0.0] * n))
    non_finite = st.sampled_from([math.nan, math.inf, -math.inf]).map(
        lambda x: mutated("angles", [0.0] * 19 + [x]))
    wrong_version = st.integers(-5, 100).filter(lambda v: v != GloveJoints.VERSION).map(lambda v: mutated("v", v))
    wrong_type = st.sampled_from(["angles", "seq", "src_ns", "calib_hash"]).flatmap(
        lambda name: st.one_of(st.text(max_size=3), st.binary(max_size=3), st.none(), st.booleans())
        .filter(lambda v: not (name == "calib_hash" and isinstance(v, str)))
        .map(lambda v: mutated(name, v)))
    garbage = st.binary(min_size=1, max_size=200)
    return st.one_of(garbage, wrong_length, non_finite, wrong_version, wrong_type)


def test_hypothesis_malformed_payloads_are_dropped_over_zenoh(fabric):
    sender, receiver = fabric(), fabric()
    delivered = []
    sub = Subscription(receiver, "glove/left/joints", lambda msg, key, t: delivered.append(msg), spec=GLOVE_JOINTS)
    raw_pub = sender.declare_publisher("glove/left/joints")
    probe = GloveJoints(angles=[0.0] * 20, calib_hash="", seq=1, src_ns=1, pub_ns=1).encode()
    base = routed(lambda: raw_pub.put(probe), sub)
    wait_until(lambda: len(delivered) == base, 5, "the route probes' handlers")
    delivered.clear()
    sent = []

    @settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck))
    @given(_bad_payloads())
    def send(payload):
        raw_pub.put(payload)
        sent.append(payload)

    try:
        send()
        # A valid sentinel proves the path works and orders after the garbage.
        good = Publisher(sender, GLOVE_JOINTS, "glove/left/joints")
        good.put(GloveJoints(angles=[0.1] * 20, calib_hash=""))
        wait_until(lambda: delivered, 10, "the valid sentinel after the garbage")
        assert sub.received == base + len(sent) + 1
        assert sub.drops.total == len(sent)
        assert sub.drops.by_key["glove/left/joints"] == len(sent)
        assert len(delivered) == 1 and delivered[0].angles == [0.1] * 20
        good.close()
    finally:
        raw_pub.undeclare()
        sub.close()


def test_latest_reports_staleness(fabric):
    pub_s, sub_s = fabric(), fabric()
    latest = Latest()
    sub = Subscription(sub_s, "glove/left/joints", latest, spec=GLOVE_JOINTS)
    pub = Publisher(pub_s, GLOVE_JOINTS, "glove/left/joints")
    try:
        assert latest.get() is None
        routed(lambda: pub.put(GloveJoints(angles=[0.0] * 20, calib_hash="")), sub)
        assert latest.get(max_age_s=1.0) is not None
        wait_until(lambda: latest.get(max_age_s=0.2) is None, 5, "the newest sample to be older than 0.2 s")
        assert latest.get(max_age_s=5.0).msg.angles == [0.0] * 20
    finally:
        pub.close()
        sub.close()


def test_handler_exception_is_counted_not_raised(fabric):
    pub_s, sub_s = fabric(), fabric()

    def boom(msg, key, t):
        raise RuntimeError("app bug")

    sub = Subscription(sub_s, "glove/left/joints", boom, spec=GLOVE_JOINTS)
    pub = Publisher(pub_s, GLOVE_JOINTS, "glove/left/joints")
    try:
        sent = routed(lambda: pub.put(GloveJoints(angles=[0.0] * 20, calib_hash="")), sub)
        wait_until(lambda: sub.drops.by_reason["handler_error"] == sent, 5, "every sample's handler error counted")
        assert sub.drops.total == sent
    finally:
        pub.close()
        sub.close()
