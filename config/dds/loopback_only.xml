<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS 2.x (ROS 2 Jazzy) profile: every socket of a participant on the loopback interface, data through
  shared memory where both ends are on this machine. vphmpc_ros/ros/env.py applies it (FASTRTPS_DEFAULT_PROFILES_FILE
  and FASTDDS_DEFAULT_PROFILES_FILE) together with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT, so that this file
  alone decides the transports: with LOCALHOST, rmw_fastrtps_cpp (Jazzy) appends its own UDPv4 transport, without
  an interface allowlist, whose send sockets bind 0.0.0.0 and every external interface. README: "Environment
  variables: DDS stays on this machine" (opt out with VPHMPC_DDS_LOCALHOST_ONLY=0).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>vphmpc_udp_loopback</transport_id>
        <type>UDPv4</type>
        <!-- input and output sockets bound to 127.0.0.1 only -->
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <!-- participants found through the initial peer below: 32 per domain, as rmw_fastrtps_cpp's
             LOCALHOST transport (Fast DDS's default, 4, would leave the later processes of a stack unmatched) -->
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>vphmpc_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="vphmpc_loopback_only" is_default_profile="true">
      <rtps>
        <builtin>
          <!-- Participants announce themselves every 0.2 s, not every 3 s (Fast DDS's default): a participant that
               missed another's first announcements (seen: the runner's monitor and a stack started together) found
               it only at the next periodic one, up to 2.9 s later; with 0.2 s the simulator's wait for the
               runner's match was 0.013-0.134 s in 10 of 10 runs of tools/bench_stack.py (before: 2.6-2.9 s in 2
               of 6). On loopback the extra announcements cost nothing measurable. -->
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>200000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
          <!-- An explicit unicast discovery locator: with none, Fast DDS also listens for discovery on the
               multicast group 239.255.0.1 (a socket bound to that group, not to loopback). -->
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <!-- discovery by unicast to the other participants of the domain on this machine -->
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
        <userTransports>
          <transport_id>vphmpc_shm</transport_id>
          <transport_id>vphmpc_udp_loopback</transport_id>
        </userTransports>
        <!-- no builtin UDPv4 transport: it would bind 0.0.0.0 and every interface -->
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
