<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS: UDPv4 as the only transport (no shared memory at all), for bench/in_netns.py.

  rmw_fastrtps applies a profile's transports only under ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
  (or SYSTEM_DEFAULT); under LOCALHOST it adds shared memory back (doc/ros2_tools.md). SUBNET
  discovery is multicast, which leaves a real host: this profile is for a network namespace
  whose only interface is lo, never for a shell of a networked machine.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udp_only</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="force_control_udp_only" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>udp_only</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
