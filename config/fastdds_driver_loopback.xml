<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The driver's (and the trajectory node's) Fast DDS profile where the discovery range is
  LOCALHOST (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and no profile file is set. What
  fastdds_driver.xml sets (announcements every 0.25 s, reliable writers' heartbeats every
  50 ms), and the loopback set-up rmw_fastrtps makes for LOCALHOST, but over UDP alone: no
  shared-memory transport. A publish to a shared-memory reader takes that reader's port lock;
  when the reader's process is stopped while it holds the lock (a stalled RViz, a paused
  node), the publish waits up to 1 s for it, holding Python's lock, and with it the driver's
  control cycle and its heartbeat (measured: doc/driver-threads.md). Over UDP a stopped reader
  costs its own messages only. The process runs with the range SYSTEM_DEFAULT so that
  rmw_fastrtps leaves these transports as they are; this file keeps it on loopback: the one
  interface 127.0.0.1, no multicast, the peers 127.0.0.1 (32 participants, as rmw_fastrtps's
  LOCALHOST set-up).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>crossstrip_loopback_udp</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="crossstrip_driver_loopback" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>250000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
          <metatrafficUnicastLocatorList>
            <locator/>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
        <userTransports>
          <transport_id>crossstrip_loopback_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <data_writer profile_name="crossstrip_reliable_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
