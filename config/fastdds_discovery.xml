<?xml version="1.0" encoding="UTF-8" ?>
<!--
  scara_smc's default Fast DDS participant profile: only discovery's initial announcements
  differ from Fast DDS's defaults (5, 100 ms apart). Processes of a graph start within the
  same second; an announcement sent before its peer's participant exists is lost, and the
  next one comes with the periodic announcement, 3 s later, so a graph used to connect in
  about 4 s. With 30 announcements 100 ms apart it connects in about 1 s.

  Used by the nodes and tools when neither FASTRTPS_DEFAULT_PROFILES_FILE nor
  FASTDDS_DEFAULT_PROFILES_FILE is set (scara_smc.tools.ros_env.use_discovery_profile).
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="scara_smc_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <initialAnnouncements>
              <count>30</count>
              <period><sec>0</sec><nanosec>100000000</nanosec></period>
            </initialAnnouncements>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="scara_smc_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
