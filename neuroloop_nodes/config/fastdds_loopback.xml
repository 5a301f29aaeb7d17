<?xml version="1.0" encoding="UTF-8"?>
<!--
  NeuroLoop's Fast DDS participant profile: every receiving socket of every node on loopback.
  Every NeuroLoop process that starts ROS points FASTRTPS_DEFAULT_PROFILES_FILE here
  (neuroloop_nodes/nodes/dds.py), unless the user names a profile of their own in that variable.

  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST limits whom a participant looks for, not who can reach it:
  without this file its discovery and data sockets bind 0.0.0.0. Here the UDPv4 transport is
  allow-listed to 127.0.0.1 (discovery 7410+, data 7411+ and every data port bind 127.0.0.1) and
  large messages go over shared memory. With LOCALHOST, rmw_fastrtps appends a UDPv4 transport of
  its own after these; its receive sockets cannot bind (ours hold the ports on 127.0.0.1) and only
  its send sockets remain (docs/design.md, "Network exposure").

  Discovery is left at Fast DDS's defaults: a 5 s lease with faster announcements lost messages
  under load (a participant dropped while both cores were busy; tests/ros/test_recording.py).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>neuroloop_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>neuroloop_udp_loopback</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>32</maxInitialPeersRange>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="neuroloop_loopback" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>neuroloop_shm</transport_id>
        <transport_id>neuroloop_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
