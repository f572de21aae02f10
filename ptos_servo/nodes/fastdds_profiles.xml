<?xml version="1.0" encoding="UTF-8"?>
<!--
  ptos_servo's Fast DDS profile (loaded by ptos_servo.nodes.dds unless
  FASTRTPS_DEFAULT_PROFILES_FILE names another). It changes one thing: a reliable writer
  announces what it has (a heartbeat) every 0.1 s instead of Fast DDS's default 3 s, so that
  a sample lost on the way (a reader that stalled until its shared-memory port of 512 messages
  overflowed) is sent again within about 0.1 s. Until then the reader holds every later sample
  back, and a writer that ends before its next heartbeat takes them all with it: a recorder
  lost the last 0.54 s of a lockstep run's controller_state so. Every QoS a node asks for
  (history, reliability, durability) is still the node's own.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="ptos_servo_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
