<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS transports of a cell split over hosts (README, "Two hosts"): the
  32 MiB shared-memory segment between the processes of one host, as in
  fastdds.xml, and UDP on every interface to the others (fastdds.xml keeps
  UDP on loopback). Fast DDS uses shared memory only between participants of
  the same host. Large UDP messages (a camera image is 2.56 MB) need large
  socket buffers: the sizes below, and the kernel's limits raised to match
  (sysctl net.core.rmem_max / wmem_max).
  Use: FASTRTPS_DEFAULT_PROFILES_FILE=<this file> on every host.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_large</transport_id>
      <type>SHM</type>
      <segment_size>33554432</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>udp_hosts</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>8388608</sendBufferSize>
      <receiveBufferSize>8388608</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="cell_participant_hosts" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>shm_large</transport_id>
        <transport_id>udp_hosts</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
