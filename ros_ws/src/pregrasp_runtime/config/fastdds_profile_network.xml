<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS participant profile of scripts/_env.sh when the graph spans machines
  (ROS_AUTOMATIC_DISCOVERY_RANGE other than LOCALHOST): fastdds_profile.xml's lease, with Fast DDS's
  own transports, which bind every interface. The lease and why it is 10 s: fastdds_profile.xml.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="pregrasp_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>10</sec><nanosec>0</nanosec></leaseDuration>
          <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
