"""drivers.zenoh_config: loopback-only peers, scouting off, short lease, clear errors."""

from __future__ import annotations

import json
import threading
import time

import pytest
import zenoh

from drivers import zenoh_config as zc


def test_default_config_is_explicit_and_quiet():
    d = zc.config_dict(listen=["tcp/127.0.0.1:7447"])
    assert d["mode"] == "peer"
    assert d["listen"]["endpoints"] == ["tcp/127.0.0.1:7447"]
    assert d["connect"]["endpoints"] == []
    assert d["scouting"]["multicast"]["enabled"] is False
    assert d["scouting"]["gossip"]["enabled"] is False
    assert d["transport"]["link"]["tx"] == {"lease": 1000, "keep_alive": 4}
    cfg = zc.make_config(connect=["tcp/127.0.0.1:7447"])
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
    assert json.loads(cfg.get_json("listen/endpoints")) == []
    assert json.loads(cfg.get_json("transport/link/tx/lease")) == 1000
    assert json.loads(cfg.get_json("transport/unicast/lowlatency")) is True
    assert json.loads(cfg.get_json("transport/unicast/qos/enabled")) is False
    universal = zc.config_dict(lowlatency=False)["transport"]["unicast"]
    assert universal == {"lowlatency": False, "qos": {"enabled": True}}


@pytest.mark.parametrize("listener_low, dialer_low", [(True, False), (False, True)])
def test_a_peer_on_the_universal_transport_still_links_and_answers(listener_low, dialer_low):
    """Our sessions use zenoh's low-latency transport; a peer with zenoh's default one (a
    router, a user's own session) links with them and a query gets its reply."""
    ep = zc.loopback_endpoint()
    a = zenoh.open(zc.make_config(listen=[ep], lowlatency=listener_low))
    try:
        q = a.declare_queryable("t/echo", lambda q: q.reply(q.key_expr, q.payload.to_bytes()))
        b = zenoh.open(zc.make_config(connect=[ep], lowlatency=dialer_low))
        try:
            got: list[bytes] = []
            deadline = time.monotonic() + 5.0
            while not got and time.monotonic() < deadline:  # until the link is up
                got = [r.ok.payload.to_bytes() for r in b.get("t/echo", payload=b"ping",
                                                              timeout=1.0) if r.ok]
            assert got == [b"ping"]
        finally:
            b.close()
        q.undeclare()
    finally:
        a.close()


@pytest.mark.parametrize("bad", ["127.0.0.1:7447", "tcp/127.0.0.1", "tcp/127.0.0.1:99999",
                                 "http://x:1", ""])
def test_bad_endpoint_named(bad):
    with pytest.raises(ValueError, match="--plant"):
        zc.parse_endpoint(bad, "--plant")


def test_bad_options_named():
    with pytest.raises(ValueError, match="mode"):
        zc.config_dict(mode="mesh")
    with pytest.raises(ValueError, match="connect"):
        zc.config_dict(mode="client")
    with pytest.raises(ValueError, match="lease_ms"):
        zc.config_dict(lease_ms=5)
    with pytest.raises(ValueError, match="sequence"):
        zc.config_dict(listen="tcp/127.0.0.1:7447")


def test_loopback_classification():
    assert zc.is_loopback("tcp/127.0.0.1:7447")
    assert zc.is_loopback("tcp/localhost:7447")
    assert zc.is_loopback("tcp/[::1]:7447")
    assert not zc.is_loopback("tcp/0.0.0.0:7447")
    assert not zc.is_loopback("tcp/192.168.1.4:7447")


def test_port_in_use_raises_naming_endpoint():
    ep = zc.loopback_endpoint()
    with zc.open_session(listen=[ep]):
        with pytest.raises(OSError, match=ep.split("/")[1]):
            zc.open_session(listen=[ep])


def test_two_peers_link_on_loopback_and_dead_peer_is_seen():
    ep = zc.loopback_endpoint()
    got, gone = threading.Event(), threading.Event()
    with zc.open_session(listen=[ep]) as a:
        sub = a.liveliness().declare_subscriber(
            "t/alive", lambda s: (got if s.kind == zenoh.SampleKind.PUT else gone).set(),
            history=True)
        b = zc.open_session(connect=[ep])
        b.liveliness().declare_token("t/alive")
        assert got.wait(5.0), "peer's token not seen over the explicit loopback link"
        b.close()
        assert gone.wait(2.0), "closed peer's token did not vanish"
        sub.undeclare()


def test_lease_by_run_mode():
    """Realtime keeps the short lease (a hung peer is dropped within its ticks' reach);
    lockstep has zenoh's 10 s, beyond the runner's step timeout that catches a hung plant
    there, so a process starved of CPU for a second is not a lost peer."""
    from hil.runner import RunConfig

    assert zc.lease_for("realtime") == zc.DEFAULT_LEASE_MS == 1000
    assert zc.lease_for("lockstep") == zc.LOCKSTEP_LEASE_MS == 10000
    assert zc.lease_for("lockstep") > 1000 * RunConfig().step_timeout_s
    d = zc.config_dict(connect=["tcp/127.0.0.1:7447"], lease_ms=zc.lease_for("lockstep"))
    assert d["transport"]["link"]["tx"]["lease"] == 10000
    with pytest.raises(ValueError, match="mode"):
        zc.lease_for("fast")
