<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The driver's (and the trajectory node's) DDS participant announces itself every 0.25 s instead
  of Fast DDS's 3 s, so that a node started while the driver runs discovers it (and hears
  driver_state) within a second: measured 0.02-2.7 s with the default, 0.02-0.43 s with this.
  Their reliable writers send a heartbeat every 50 ms while a sample is unacknowledged, instead
  of every 3 s: a reader acknowledges a sample on a heartbeat, and the trajectory node waits for
  the acknowledgement of its last stop before it exits (measured: not acknowledged within 2 s
  with the default, 0.05 s with this). Used only when no Fast DDS profile file is set
  (FASTRTPS_DEFAULT_PROFILES_FILE, FASTDDS_DEFAULT_PROFILES_FILE).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="crossstrip_driver_announcing" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>250000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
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
