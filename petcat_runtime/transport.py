"""The default DDS transport: loopback and shared memory only, nothing bound elsewhere.

``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` limits whom Fast DDS *discovers*, not where it
*listens*: rmw_fastrtps still binds its UDP sockets on every interface (0.0.0.0 and the
machine's address), so any host that reaches those ports can unicast into the graph. In the
default mode petcat gives Fast DDS an XML profile whose only transports are UDPv4 on
127.0.0.1 and shared memory, with discovery by unicast to 127.0.0.1. rmw_fastrtps adds an
"any address" locator of its own for ``LOCALHOST`` (which reopens a socket on every
interface), so the processes petcat starts run with the range ``SUBNET`` over that profile:
the transport cannot reach past the machine, so the effect is localhost and nothing else.

Applied only when the user chose nothing else: range unset or ``LOCALHOST``, no
``ROS_STATIC_PEERS``, no profile file of their own, Fast DDS as the RMW. SUBNET and
static-peer setups (the real robot split across machines) are left as they are.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import tempfile
from collections.abc import MutableMapping

#: Set in the environment of every process that runs on the loopback profile (inherited by
#: the nodes run_all starts), so that a child sees the choice was made, not a user's SUBNET.
MARKER = "PETCAT_DDS_TRANSPORT"
LOOPBACK = "loopback"
#: ``PETCAT_DDS_TRANSPORT=fastdds`` keeps Fast DDS's own transports in the default mode too
#: (every interface: only for debugging a discovery problem).
FASTDDS_OWN = "fastdds"
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
#: Participant ids probed on 127.0.0.1 for discovery (Fast DDS's default is 4, fewer than
#: the graph, its recorder, camera, monitor and a user's tools together).
MAX_PARTICIPANTS = 32

LOOPBACK_PROFILE = f"""<?xml version="1.0" encoding="UTF-8" ?>
<!-- petcat's default Fast DDS transport (petcat_msgs_py/transport.py): UDPv4 on 127.0.0.1
     and shared memory only, discovery by unicast to 127.0.0.1, no multicast. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>petcat_udp_loopback</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>{MAX_PARTICIPANTS}</maxInitialPeersRange>
        <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>petcat_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="petcat_loopback" is_default_profile="true">
      <rtps>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </defaultUnicastLocatorList>
        <userTransports>
          <transport_id>petcat_udp_loopback</transport_id>
          <transport_id>petcat_shm</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
"""


def wants_loopback(environ: MutableMapping[str, str]) -> bool:
    """The user left discovery at its local default (or a parent petcat process chose the
    loopback transport already)."""
    if environ.get(MARKER) == LOOPBACK:
        return True
    if environ.get(MARKER) == FASTDDS_OWN:
        return False
    if environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST") != "LOCALHOST":
        return False
    if environ.get("ROS_STATIC_PEERS", "").strip():
        return False
    if any(environ.get(v) for v in PROFILE_VARIABLES):
        return False  # the user's own Fast DDS profile
    return environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") == "rmw_fastrtps_cpp"


def profile_path() -> pathlib.Path:
    """Where the profile is written: per user, named by its content (never stale)."""
    digest = hashlib.sha256(LOOPBACK_PROFILE.encode()).hexdigest()[:12]
    return pathlib.Path(tempfile.gettempdir()) / f"petcat-{os.getuid()}" / (
        f"fastdds_loopback_{digest}.xml")


def write_profile() -> pathlib.Path:
    path = profile_path()
    if not path.exists() or path.read_text() != LOOPBACK_PROFILE:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(LOOPBACK_PROFILE)
        tmp.replace(path)
    return path


def use_loopback_transport(environ: MutableMapping[str, str] | None = None) -> bool:
    """Before rclpy is initialised: in the default local mode, point Fast DDS at the
    loopback profile (this process and the ones it starts). Returns whether it did."""
    env = os.environ if environ is None else environ
    if not wants_loopback(env):
        return False
    path = str(write_profile())
    for variable in PROFILE_VARIABLES:
        env[variable] = path
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"  # see the module docstring
    env["ROS_STATIC_PEERS"] = ""
    env[MARKER] = LOOPBACK
    return True


def describe(environ: MutableMapping[str, str] | None = None) -> str:
    """One line for logs: what the graph can be reached from."""
    env = os.environ if environ is None else environ
    if env.get(MARKER) == LOOPBACK:
        return "localhost only (Fast DDS on 127.0.0.1 and shared memory)"
    peers = env.get("ROS_STATIC_PEERS", "").strip()
    rng = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return f"discovery {rng}" + (f", static peers {peers}" if peers else "")
