<?xml version="1.0" encoding="UTF-8" ?>
<!-- Copyright 2026 xdrr_ros authors. Apache-2.0.
     OPT-IN Fast DDS profile (never loaded by default): UDP on the loopback interface only, plus shared memory.
     ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (the nodes' default) stops announcements leaving the machine, but
     Fast DDS still listens on every interface's unicast ports, so a participant elsewhere that is given this
     machine's address (ROS_STATIC_PEERS) can still connect. With this profile the sockets are bound to
     127.0.0.1 and nothing off the machine can reach the nodes:
       export FASTRTPS_DEFAULT_PROFILES_FILE=/path/to/config/fastdds_loopback_only.xml
     It replaces the user's own profile file (merge it into yours instead) and rules out ROS_STATIC_PEERS
     and every other multi-host set-up. See docs/security.md; tested in test/test_network_exposure.py. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>xdrr_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>xdrr_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="xdrr_loopback_only" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>xdrr_udp_loopback</transport_id>
        <transport_id>xdrr_shm</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
