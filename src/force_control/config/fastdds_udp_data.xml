<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS: user data (topics, services) over UDP on this host as well, not shared memory.

  With Fast DDS 2.14 (ROS 2 Jazzy), a process killed by SIGKILL can leave the others' shared
  memory state towards it stale: about one restart in 85 here never received its publishers'
  samples (doc/reliability.md). UDP keeps no such state. Discovery is unchanged, so nodes with
  and without this profile talk to each other. Use it where a node may be killed and restarted:

      export FASTRTPS_DEFAULT_PROFILES_FILE=$(ros2 pkg prefix force_control)/share/force_control/config/fastdds_udp_data.xml
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="force_control_udp_data" is_default_profile="true">
      <rtps>
        <defaultUnicastLocatorList>
          <locator><udpv4/></locator>
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
  </profiles>
</dds>
