<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The graph's Fast DDS profile (shake_table_graph.middleware): the default of every data writer.

  nackSupressionDuration: how long after sending a sample the writer ignores a reader's negative acknowledgement of
  it (Fast DDS's default: 0). With 0, every sample sent to a reliable reader of another process arms a zero-length
  timer of that reader's proxy, and Fast DDS's event thread wakes, takes the writer's lock and walks the proxy's
  changes: four wake-ups a step in the 1 kHz loop process (the state to the recorder and the scorer, the command and
  the disturbance to the recorder), 35-60 us of CPU a step on that thread and lock waits in the publishing one.
  With 10 ms the timer stays armed across ten steps. What it delays: the answer to a NACK that arrives within 10 ms of
  the sample it asks for again (a reader asks when a heartbeat shows it a gap; the heartbeats come later), so a lost
  sample is still sent again; reliability, history and the delivery of every sample are unchanged.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="shake_table_writer" is_default_profile="true">
      <times>
        <nackSupressionDuration>
          <sec>0</sec>
          <nanosec>10000000</nanosec>
        </nackSupressionDuration>
      </times>
    </data_writer>
  </profiles>
</dds>
