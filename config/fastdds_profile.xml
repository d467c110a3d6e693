<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS participant defaults of every process started under scripts/env.sh
     (FASTRTPS_DEFAULT_PROFILES_FILE, unless already set). Only discovery differs from Fast
     DDS's defaults: its start-up and the lease. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="humanoid_graph" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <!-- A graph's six nodes come up over ~3 s on two cores; with Fast DDS's 5 quick
                 announcements (0.5 s) a node started later matched an earlier one only at its
                 next 3 s periodic announcement. 30 x 0.1 s spans the start-up. -->
            <initialAnnouncements>
              <count>30</count>
              <period><nanosec>100000000</nanosec></period>
            </initialAnnouncements>
            <!-- A participant that sends nothing for this long is gone (a SIGKILLed node): its
                 services and topics leave the others' graph then, so a goal waiting on a
                 killed planner fails after 5 s, not Fast DDS's 20. Any message counts as a
                 sign of life; an idle node announces itself every second, so it has to miss
                 four announcements in a row to be dropped. -->
            <leaseDuration><sec>5</sec></leaseDuration>
            <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
