<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The Fast DDS profile the graph's nodes load unless the user gives their own
  (uw_arm_sim/graph/middleware.py says when; the README's Performance section says why).

  One setting, on every writer of the process: NACK suppression for 10 ms instead of 0.
  After a reliable writer sends a sample to a reader in another process, Fast DDS arms
  that reader's NACK-suppression timer; a timer of 0 s fires at once, so the process's
  event thread woke once per sample and reader (the plant: 5-8 times a step with a
  recorder), preempting the node's own thread each time. A timer of 10 ms stays armed
  across the steps that follow, and arming an armed timer wakes nobody.

  What it changes besides: a NACK for a sample sent less than 10 ms before is ignored,
  and the reader asks again at the writer's next heartbeat, so a sample lost on the way
  is sent again up to 10 ms later than with the default. Acknowledgements, and so
  wait_for_all_acked at the end of a run, are untouched. rmw_fastrtps_cpp still sets every ROS QoS (reliability, durability,
  history, depth) over this profile.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="uw_arm_writer" is_default_profile="true">
    <times>
      <nackSupressionDuration>
        <sec>0</sec>
        <nanosec>10000000</nanosec>
      </nackSupressionDuration>
    </times>
  </data_writer>
</profiles>
