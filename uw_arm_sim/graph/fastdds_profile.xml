<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The Fast DDS profile the graph's nodes load unless the user gives their own
  (uw_arm_sim/graph/middleware.py says when; docs/performance.md measures what it saves).

  Two settings, on every writer of the process.

  NACK suppression for 10 ms instead of 0. After a reliable writer sends a sample to a
  reader in another process, Fast DDS arms that reader's NACK-suppression timer; a timer
  of 0 s fires at once, so the process's event thread woke once per sample and reader
  (the plant: 5-8 times a step with a recorder), preempting the node's own thread each
  time. A timer of 10 ms stays armed across the steps that follow, and arming an armed
  timer wakes nobody. What it changes besides: a NACK for a sample sent less than 10 ms
  before is ignored, and the reader asks again at the writer's next heartbeat.

  A heartbeat every 0.1 s instead of 3 s. A reader asks for what it lost only when a
  heartbeat comes, and one request names at most 256 samples, so a reader that lost a
  burst (a recorder held 2 s: over a thousand samples a topic) was sent them again over
  many heartbeats: with 3 s, more than the 5 s a node waits for acknowledgements at its
  end, and the bag lost the rest. At 0.1 s the repairs take about a second. It costs a
  small message a writer every 0.1 s while a reader has not acknowledged everything.

  What a reader acknowledges, and so what wait_for_all_acked at the end of a run waits
  for, is unchanged; the acknowledgements come at each heartbeat, so sooner.
  rmw_fastrtps_cpp still sets every ROS QoS (reliability, durability, history, depth)
  over this profile.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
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
