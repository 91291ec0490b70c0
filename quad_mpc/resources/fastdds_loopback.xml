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
      </rtps>
    </participant>
  </profiles>
</dds>
