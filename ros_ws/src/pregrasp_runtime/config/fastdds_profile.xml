<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS participant profile of every process scripts/_env.sh starts (FASTRTPS_DEFAULT_PROFILES_FILE;
  set your own to override it). One change from the defaults, for issue 14 ("a dead node is reported,
  not waited on"): the participant lease. Fast DDS declares a participant that stopped announcing
  itself dead after its lease; the default (20 s lease, 3 s announcements) let a SIGKILLed planner
  look alive for about 20 s, so a fetch waited on it. A 1.2 s lease announced every 0.2 s lets
  the graph drop a killed node within about 1.2 s (measured: 1.4 s with a 1.5 s lease, 19.9 s
  with the default), and the orchestrator report it within 2 s. Announcements are sent by Fast
  DDS's own threads, not Python's, so a node busy planning stays alive; six announcements per
  lease leave room for a loaded machine. Cost: 5 small discovery packets per second per process,
  on localhost. Transports and the discovery range (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) are
  untouched: the same sockets are bound with and without this file.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="pregrasp_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>1</sec><nanosec>200000000</nanosec></leaseDuration>
          <leaseAnnouncement><sec>0</sec><nanosec>200000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
