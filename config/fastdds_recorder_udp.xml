<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of the bag recorder's process (docs/bags.md, "Transport"): UDPv4 on
  the loopback interface only, no shared-memory transport, so a stalled recorder makes
  its reliable writers resend instead of having its shared-memory port marked "not ok".
  Used with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT (bags.writer.recorder_environment):
  under LOCALHOST rmw_fastrtps sets the participant's transports itself and ignores these.
  The initial peer 127.0.0.1 finds the participants of this host as LOCALHOST does; the
  interface allowlist keeps every datagram, multicast discovery too, on the loopback.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>recorder_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="bag_recorder_udp_loopback" is_default_profile="true">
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
          <transport_id>recorder_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
