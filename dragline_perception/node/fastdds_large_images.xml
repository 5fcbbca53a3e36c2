<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile for raw camera images on one host (dragline_perception.node.dds).
  Fast DDS's shared-memory transport has 512 KB segments by default: a 640x480 rgb8 image
  (921,600 bytes) does not fit, falls back to fragmented UDP, and best-effort fragments are
  lost under load (measured: 1,150 of 1,800 frames reached the node in 60 s). With 16 MB
  segments every frame arrived (bench/node_latency.py). UDP stays for other hosts.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_large</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="large_images" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>shm_large</transport_id>
        <transport_id>udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
