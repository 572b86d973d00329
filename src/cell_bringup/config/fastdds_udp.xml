<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS over UDP only, on every interface: no shared memory at all. For a
  host whose processes must not reach another's through shared memory even
  on one machine (the two-host test runs both "hosts" in network namespaces
  of one kernel, which share /dev/shm).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_only</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>8388608</sendBufferSize>
      <receiveBufferSize>8388608</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="cell_participant_udp" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>udp_only</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
