<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS participant profile of every process scripts/_env.sh starts (FASTRTPS_DEFAULT_PROFILES_FILE;
  set your own to override it) on the default, localhost-only graph (ROS_AUTOMATIC_DISCOVERY_RANGE=
  LOCALHOST; any other range gets fastdds_profile_network.xml, the same lease on every interface).
  Two changes from the defaults.

  The transports: shared memory and UDP on 127.0.0.1 alone. The discovery range keeps discovery on
  this machine, but Fast DDS still binds its receiving UDP ports (the domain's RTPS ports) on every
  interface: with the range alone, 0.0.0.0; with this file, 127.0.0.1 (the sockets left on other
  addresses are send-only, on ephemeral ports).

  The participant lease, 10 s announced every 1 s (the defaults: 20 s, every 3 s), so that a killed
  node's endpoints leave the graph (`ros2 node list`, a restarted node's twin) within about 10 s.

  Dead nodes are not detected with this lease but with writer liveliness on every action server's
  status topic (pregrasp_runtime/server_liveliness.py: about 1.1-1.6 s after a kill). The lease was
  1.2 s once, for that purpose; it had to go: a participant whose announcements are late by more than
  the lease on a loaded machine is dropped by the peers that missed them, and Fast DDS 2.14 never
  re-sends that participant's endpoints to a peer that dropped it while it did not drop the peer
  (Fast-DDS issues #155, #457): the server stays out of that peer's graph for good (CI lost
  /plan_reach that way for a whole test module). Ten announcements per lease make such a drop need a
  10 s silence. Cost: one small discovery packet per second per process, on localhost.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>pregrasp_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>pregrasp_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="pregrasp_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>pregrasp_shm</transport_id>
        <transport_id>pregrasp_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>10</sec><nanosec>0</nanosec></leaseDuration>
          <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
