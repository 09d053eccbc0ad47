<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile for the graph. Reliable writers announce (heartbeat) every
     50 ms instead of every 3 s, so the last messages of a run are acknowledged,
     and a node can exit knowing they were delivered, within 50 ms. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="uw_arm_default_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
