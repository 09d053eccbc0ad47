<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The profile the graph's nodes load under LOCALHOST discovery unless the user gives their
  own (uw_arm_sim/graph/middleware.py says when): fastdds_profile.xml's writer settings
  (its comments say what they do), and the participant's transport, UDPv4 alone.

  No shared memory. Fast DDS 2.14's shared-memory health check makes a port's file again
  when its listener has not taken for over a second (a process stopped or starved), and
  sometimes one writer process moved to the new file while a reader still mapped the old
  one: everything that process sent from then on reached no reader, and nothing said so
  (docs/faults.md: 6 of 240 runs with a recorder held 2 s; none over UDPv4). What this
  costs in steps/s: docs/performance.md.

  Discovery as rmw_fastrtps's LOCALHOST range sets it up: no multicast, announcements to
  127.0.0.1 (the ports of up to 32 participants), metatraffic on a unicast port. rmw
  would add shared memory to that, so the node runs with
  ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT, under which it leaves this profile alone.
  Nodes on rmw's own LOCALHOST settings (a ros2 tool, a user's node) discover these and
  talk to them over UDPv4.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>uw_arm_udpv4</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>32</maxInitialPeersRange>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="uw_arm_localhost_udp" is_default_profile="true">
    <rtps>
      <builtin>
        <metatrafficUnicastLocatorList>
          <locator><udpv4/></locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
      <userTransports>
        <transport_id>uw_arm_udpv4</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
  <data_writer profile_name="uw_arm_writer" is_default_profile="true">
    <times>
      <nackSupressionDuration>
        <sec>0</sec>
        <nanosec>10000000</nanosec>
      </nackSupressionDuration>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
