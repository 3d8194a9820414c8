<?xml version="1.0" encoding="UTF-8"?>
<!--
  The alternative measured and not chosen (docs/bags.md, "Transport"): the recorder keeps
  Fast DDS's shared-memory transport, with a health-check timeout of 30 s on the ports it
  creates (healthy_check_timeout_ms is stored in the port, so every sender's watchdog
  uses the listener's value), beside UDPv4 on the loopback interface.  Used, like
  fastdds_recorder_udp.xml, with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>recorder_shm_long_health_check</transport_id>
        <type>SHM</type>
        <healthy_check_timeout_ms>30000</healthy_check_timeout_ms>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>recorder_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="bag_recorder_shm_long_health_check" is_default_profile="true">
      <rtps>
        <builtin>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
        <userTransports>
          <transport_id>recorder_shm_long_health_check</transport_id>
          <transport_id>recorder_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
