<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The driver's DDS participant announces itself every 0.25 s instead of Fast DDS's 3 s, so that a
  node started while the driver runs discovers it (and hears driver_state) within a second:
  measured 0.02-2.7 s with the default, 0.02-0.43 s with this. The driver uses this profile only
  when no Fast DDS profile file is set (FASTRTPS_DEFAULT_PROFILES_FILE, FASTDDS_DEFAULT_PROFILES_FILE).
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
  </profiles>
</dds>
