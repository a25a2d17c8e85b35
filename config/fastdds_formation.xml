<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for large formations on one machine (formation_planner_ros).

  A replan of 64 drones publishes 64 Paths of about 21 kB at once (1.3 MB).
  With Fast DDS's defaults (a 0.5 MB shared-memory segment, 208 kB socket
  buffers) samples of such a burst are dropped and wait for the writer's
  next heartbeat, every 3 s: the paths of some drones arrive 3 s late.
  This profile gives the shared-memory transport a 16 MB segment, the UDP
  transport 4 MB buffers and loopback only (127.0.0.1: nothing leaves the
  machine), and a reliable writer's heartbeat every 0.1 s. Use it with

    export FASTRTPS_DEFAULT_PROFILES_FILE=<share>/formation_planner_ros/config/fastdds_formation.xml

  in every process of the graph (docs/FLEET.md). Drones on other machines
  need a UDP transport on their network interface instead of the loopback one.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>formation_shm</transport_id>
        <type>SHM</type>
        <segment_size>16777216</segment_size>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>formation_udp_loopback</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="formation_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>formation_shm</transport_id>
          <transport_id>formation_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <data_writer profile_name="formation_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
