<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of parachute_sim_node (used unless FASTRTPS_DEFAULT_PROFILES_FILE or
  FASTDDS_DEFAULT_PROFILES_FILE is set, or DEFAULT_FASTRTPS_PROFILES.xml is in the working
  directory; see parachute_sim/middleware.py). The ROS QoS of each topic still apply.

  nackSupressionDuration: after a sample goes to a reliable reader, Fast DDS starts a timer
  (default 0 s) after which the sample counts as unacknowledged; with a 0 s timer every sample
  wakes the participant's event thread, which at maximum speed (tens of thousands of samples a
  second) preempts the simulation thread about twice a sample. A 5 ms window lets one timer
  cover all the samples of those 5 ms. NACKs for a sample inside its window are ignored (it is
  still in flight); repairs otherwise work as before, on the next heartbeat.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="parachute_sim_writer" is_default_profile="true">
    <times>
      <nackSupressionDuration>
        <sec>0</sec>
        <nanosec>5000000</nanosec>
      </nackSupressionDuration>
    </times>
  </data_writer>
</profiles>
