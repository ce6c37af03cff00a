"""Zenoh session configuration for the HIL processes (loopback by default, no scouting).

Every process of the HIL stack (plant, devices, executive, runner) opens its Zenoh session
through :func:`make_config`, so the defaults are the same everywhere:

* mode ``peer`` with *explicit* endpoints only: ``listen`` where this process accepts links,
  ``connect`` where it dials out.  Nothing listens unless told to (the zenoh default would
  listen on every interface);
* multicast scouting **off** and gossip **off** (two peers with explicit endpoints link
  directly; a Zenoh router, ``zenohd`` or a session in ``router`` mode, links three or more);
* the link lease by run mode (:func:`lease_for`): realtime, a short one (1000 ms,
  keep-alive every lease/4), so a *hung* peer is declared dead in about 0.75 s instead of
  the 10 s default - its ticks could not wait longer; lockstep, zenoh's 10 s, since there
  a hung plant is caught by the step timeout (a request unanswered for
  ``step_timeout_s``), and a 1 s lease only turned a process that got no CPU for a second
  on a loaded machine into a lost peer (the rare "plant lost during step N (its liveliness
  token vanished)" of full-stack runs, issue 13). A *killed* peer is seen within
  milliseconds through its liveliness token and its closed TCP link regardless of the
  lease.

The unicast transport is zenoh's *low-latency* one (``transport/unicast/lowlatency``, which
needs QoS off): each message is written to the link as it is sent, with no priority queues,
no batching and no tx thread in between. A lockstep tick crosses zenoh several times on its
path (the motor's CAN frames, the step query, its reply, the truth, the status frames), all
small messages one at a time, so the universal transport's queueing is only overhead
there: a get/reply round trip between two processes took 142-180 us instead of 211-269 us
(alternating, this VM), and ``bench_hil.py`` went 1.17x faster (median of 5 alternating
pairs). Publishers' ``express`` and priorities have no effect on it. A peer configured
otherwise (a router or a user's session with zenoh's defaults) still links and answers,
either way round.

Endpoints are zenoh locators ``tcp/HOST:PORT`` (also ``udp/``, ``tls/``, ``quic/``).  The
loopback default is ``tcp/127.0.0.1:7447``; the distributed setup is
``phoenix-hil plant --listen tcp/0.0.0.0:7447`` on the vehicle host and
``--plant tcp/HOST:7447`` on the firmware host, or both pointed at a router's endpoint.
"""

from __future__ import annotations

import ipaddress
import json
import re
import socket
from collections.abc import Sequence
from typing import Any

import zenoh

DEFAULT_PORT = 7447
"""The zenoh default port, used by ``--listen``/``--plant`` examples."""

LOOPBACK_ENDPOINT = f"tcp/127.0.0.1:{DEFAULT_PORT}"
"""Where the plant listens unless told otherwise."""

DEFAULT_LEASE_MS = 1000
"""Link lease (ms) of realtime runs: a peer silent for this long is dropped (and its tokens
vanish)."""

LOCKSTEP_LEASE_MS = 10000
"""Link lease (ms) of lockstep runs (zenoh's default): their step timeout catches a hung
plant; the lease only has to outlast a process starved of CPU by the rest of the machine."""

DEFAULT_KEEP_ALIVE = 4
"""Keep-alive messages per lease period."""

_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic)/(\[[0-9A-Fa-f:.]+\]|[^:/\[\]\s]+):(\d{1,5})$")
MODES = ("peer", "client", "router")


def lease_for(mode: str) -> int:
    """The link lease (ms) of a process of a ``realtime`` or ``lockstep`` run."""
    if mode not in ("realtime", "lockstep"):
        raise ValueError(f"mode: {mode!r} is not realtime or lockstep")
    return DEFAULT_LEASE_MS if mode == "realtime" else LOCKSTEP_LEASE_MS


def parse_endpoint(text: str, option: str = "endpoint") -> str:
    """Check a zenoh locator ``PROTO/HOST:PORT`` and return it unchanged.

    Raises ``ValueError`` naming ``option`` when the text is not a locator or the port is
    out of 1..65535 (port 0, "any free port", is allowed only for listening; callers
    that accept it pass it through :func:`make_config` directly).
    """
    match = _ENDPOINT.match(text.strip()) if isinstance(text, str) else None
    if match is None:
        raise ValueError(
            f"{option}: {text!r} is not a zenoh endpoint; expected PROTO/HOST:PORT, "
            f"e.g. tcp/127.0.0.1:{DEFAULT_PORT}"
        )
    port = int(match.group(3))
    if not 0 <= port <= 65535:
        raise ValueError(f"{option}: port {port} out of range 0..65535 in {text!r}")
    return text.strip()


def is_loopback(endpoint: str) -> bool:
    """True when the endpoint's host is a loopback address (127.0.0.0/8, ::1, localhost)."""
    host = parse_endpoint(endpoint).split("/", 1)[1].rsplit(":", 1)[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def config_dict(
    *,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    mode: str = "peer",
    lease_ms: int = DEFAULT_LEASE_MS,
    keep_alive: int = DEFAULT_KEEP_ALIVE,
    gossip: bool = False,
    multicast: bool = False,
    lowlatency: bool = True,
) -> dict[str, Any]:
    """The zenoh configuration as a plain dict (see :func:`make_config`)."""
    if mode not in MODES:
        raise ValueError(f"mode: {mode!r} is not one of {', '.join(MODES)}")
    if isinstance(listen, str) or isinstance(connect, str):
        raise ValueError("listen/connect: give a sequence of endpoints, not a single string")
    listen = [parse_endpoint(e, "listen") for e in listen]
    connect = [parse_endpoint(e, "connect") for e in connect]
    if mode == "client" and not connect:
        raise ValueError("connect: a client session needs at least one endpoint to connect to")
    if int(lease_ms) != lease_ms or lease_ms < 100:
        raise ValueError(f"lease_ms: must be an integer >= 100 ms, got {lease_ms!r}")
    if int(keep_alive) != keep_alive or keep_alive < 1:
        raise ValueError(f"keep_alive: must be an integer >= 1, got {keep_alive!r}")
    return {
        "mode": mode,
        "listen": {"endpoints": listen},
        "connect": {"endpoints": connect},
        "scouting": {
            "multicast": {"enabled": bool(multicast)},
            "gossip": {"enabled": bool(gossip)},
        },
        # shared-memory transport off: it leaves a /dev/shm/*.zenoh segment behind whenever
        # a process is killed, and our payloads are small
        "transport": {
            "link": {"tx": {"lease": int(lease_ms), "keep_alive": int(keep_alive)}},
            "shared_memory": {"enabled": False},
            "unicast": {"lowlatency": bool(lowlatency), "qos": {"enabled": not lowlatency}},
        },
    }


def make_config(**options: Any) -> zenoh.Config:
    """A :class:`zenoh.Config` listening/connecting exactly where told, scouting off.

    Keyword options (those of :func:`config_dict`, checked there):
    ``listen``: endpoints this session accepts links on (``[]``: none).
    ``connect``: endpoints it dials (a peer retries in the background until the other
    side appears; a ``client`` fails to open if none is reachable).
    ``mode``: ``peer`` (default), ``client`` (through a router only) or ``router``.
    ``lease_ms``/``keep_alive``: link lease and keep-alives per lease.
    ``gossip``/``multicast``: scouting, both off by default (turn gossip on only to let
    three or more peers find each other over existing links).
    ``lowlatency``: zenoh's low-latency unicast transport (default on; see the module
    docstring), or its universal one with QoS (priorities, express, batching).
    """
    return zenoh.Config.from_json5(json.dumps(config_dict(**options)))


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port free on ``host`` right now (for tests and ad-hoc runs; may race)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def loopback_endpoint(port: int | None = None) -> str:
    """``tcp/127.0.0.1:PORT`` (a free port when ``port`` is None)."""
    return f"tcp/127.0.0.1:{free_tcp_port() if port is None else int(port)}"


def open_session(
    *,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    mode: str = "peer",
    lease_ms: int = DEFAULT_LEASE_MS,
) -> zenoh.Session:
    """Open a session with :func:`make_config`; errors name the endpoints involved.

    The caller must close it (``with open_session(...) as s:`` or try/finally): zenoh
    callback threads keep the interpreter alive otherwise.
    """
    cfg = make_config(listen=listen, connect=connect, mode=mode, lease_ms=lease_ms)
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        where = ", ".join([f"listen {e}" for e in listen] + [f"connect {e}" for e in connect])
        where = where or "no endpoints"
        raise OSError(f"cannot open zenoh session ({mode}; {where}): {exc}") from exc
