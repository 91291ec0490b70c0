<?xml version="1.0" encoding="UTF-8" ?>
<!--
  quad_mpc's Fast DDS profile for nodes on several computers that know each other's addresses
  (named unicast peers), e.g. the simulator on one computer and the controller on another.
  - UDPv4 only: no shared memory, so every message between two computers crosses the network,
    and nothing depends on what the computers share;
  - no multicast: discovery goes by unicast to the named peers only (the metatraffic unicast
    locator below replaces Fast DDS's default multicast one);
  - the discovery and writer timings of the loopback profile (fastdds_loopback.xml; a test
    keeps the two the same).
  Select it with QUAD_MPC_DDS_PROFILE=peers and QUAD_MPC_DDS_PEERS=ADDR[,ADDR...] (the IPv4
  address of every computer of the run, this one included): quad_mpc.ros.dds.configure_dds()
  fills the peers in below and points Fast DDS at the filled-in copy.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>quad_mpc_udp_peers</transport_id>
        <type>UDPv4</type>
        <!-- Announcements go to the well-known discovery ports of participant ids
             0..range-1 at each peer; one computer runs up to 4-6 participants of a run (a
             fleet more), more than Fast DDS's default range (4). -->
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="quad_mpc_peers" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>quad_mpc_udp_peers</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <initialPeersList>
            <!-- QUAD_MPC_DDS_PEERS -->
          </initialPeersList>
          <metatrafficUnicastLocatorList>
            <locator><udpv4/></locator>
          </metatrafficUnicastLocatorList>
          <discovery_config>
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
    <data_writer profile_name="quad_mpc_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
