<?xml version="1.0" encoding="UTF-8" ?>
<!--
  quad_mpc's default Fast DDS profile: all ROS 2 traffic stays on this machine.
  - builtin transports off (they would bind UDP on every interface and multicast everywhere);
  - one UDPv4 transport whitelisted to 127.0.0.1, plus shared memory for same-host speed.
  Selected by quad_mpc.dds.configure_dds() in every entry point and by env.sh.
  To run nodes across hosts, opt out with QUAD_MPC_DDS_PROFILE=system (use the system/Fast DDS
  default) or QUAD_MPC_DDS_PROFILE=/path/to/your_profile.xml.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>quad_mpc_udp_loopback</transport_id>
        <type>UDPv4</type>
        <!-- lo has no MULTICAST flag, so discovery on loopback runs over unicast to the
             well-known ports of participant ids 0..range-1. Fast DDS's default range (4) leaves
             pairs of higher-id participants (a run has 4-6) unable to find each other. -->
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>quad_mpc_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="quad_mpc_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>quad_mpc_udp_loopback</transport_id>
          <transport_id>quad_mpc_shm</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <!-- Nodes of a run start within ~1 s of each other and a lockstep run can last
                 only a few seconds: announce more often than Fast DDS's default (5 initial
                 announcements, then every 3 s), so a pair that missed each other's first
                 announcements still meets within ~0.5 s.
                 A participant that stops announcing (its process was killed) is dropped after
                 leaseDuration: 3 s (six announcements) instead of the 10 s we started with, so
                 a simulator notices a dead controller quickly (sim_node "controller lost"). -->
            <leaseDuration><sec>3</sec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
            <initialAnnouncements>
              <count>10</count>
              <period><sec>0</sec><nanosec>100000000</nanosec></period>
            </initialAnnouncements>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <!-- Reliable writers announce their state every 100 ms instead of Fast DDS's default 3 s,
         so "wait until every subscriber acknowledged" (end of a run, clean shutdown) returns
         within about 0.1 s rather than running into its timeout. -->
    <data_writer profile_name="quad_mpc_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
