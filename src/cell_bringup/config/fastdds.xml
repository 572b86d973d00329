<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS transports of the cell. The default shared-memory segment (512 KiB)
  cannot hold a camera image (2.56 MB), so such a message falls back to UDP
  fragments, and a best-effort subscriber (sensor-data QoS) loses it whenever
  the socket buffer overflows. A 32 MiB segment carries images between
  processes on one machine; UDP stays on loopback for the rest.
  The cell's tools point FASTRTPS_DEFAULT_PROFILES_FILE here unless it is set.

  A participant that ends without its goodbye (a SIGKILL, or a goodbye lost on
  a loaded machine: a camera stopped cleanly stayed listed over 10 s in CI)
  leaves the other participants' graphs when its lease runs out: 5 s here
  instead of Fast DDS's 20 s, announced every second (on one machine an
  announcement is not lost to the network, and any message from a participant
  renews its lease as well).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_large</transport_id>
      <type>SHM</type>
      <segment_size>33554432</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>udp_local</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="cell_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>shm_large</transport_id>
        <transport_id>udp_local</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>5</sec></leaseDuration>
          <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
