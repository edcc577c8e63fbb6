<?xml version="1.0" encoding="UTF-8"?>
<!--
  pdsr's DDS transport profile: this machine only (Fast DDS 2.14, the version of the PyPI wheels).

  Loaded for every process the project starts (scripts/env.sh exports
  FASTRTPS_DEFAULT_PROFILES_FILE, which Fast DDS 2.x reads, and FASTDDS_DEFAULT_PROFILES_FILE,
  its 3.x name). Two transports replace the built-in ones:
    - shared memory, for processes of this machine;
    - UDPv4 on the loopback interface "lo" only: every socket it opens is bound to 127.0.0.1,
      so a datagram that arrives on any other interface is never received.
  Cross-host operation is the switch PDSR_NETWORK=IFACE[,PEER...] of scripts/env.sh: it loads a
  copy of this profile with IFACE added to the allowlist below (scripts/dds_profile.py writes
  it). docs/reliability.md, "Security", says what this does and does not protect.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
    <transport_descriptors>
        <transport_descriptor>
            <transport_id>pdsr_shm</transport_id>
            <type>SHM</type>
        </transport_descriptor>
        <transport_descriptor>
            <transport_id>pdsr_udp</transport_id>
            <type>UDPv4</type>
            <!-- as many local participants as rmw_fastrtps' LOCALHOST mode looks for -->
            <maxInitialPeersRange>32</maxInitialPeersRange>
            <interfaces>
                <allowlist>
                    <interface name="lo"/>
                </allowlist>
            </interfaces>
        </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="pdsr_participant" is_default_profile="true">
        <rtps>
            <userTransports>
                <transport_id>pdsr_shm</transport_id>
                <transport_id>pdsr_udp</transport_id>
            </userTransports>
            <useBuiltinTransports>false</useBuiltinTransports>
        </rtps>
    </participant>
</profiles>
