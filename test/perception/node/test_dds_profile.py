"""The node's Fast DDS profile for raw images: large enough shared-memory segments, and never
forced on a user who chose a profile or another middleware.

Reference: Fast DDS's default shared-memory segment is 512 KB (its documentation), under the
921,600 bytes of one 640x480 rgb8 image; bench/node_latency.py measures the effect.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from dragline_perception.node.dds import PROFILE, PROFILE_VARIABLES, use_large_image_profile

NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_the_profile_holds_a_full_hd_rgb_image_in_shared_memory() -> None:
    root = ET.parse(PROFILE).getroot()
    shm = [t for t in root.iterfind(".//f:transport_descriptor", NS)
           if t.findtext("f:type", namespaces=NS) == "SHM"]  # fmt: skip
    assert len(shm) == 1
    assert int(shm[0].findtext("f:segment_size", namespaces=NS)) >= 2 * 1920 * 1080 * 3
    participant = root.find(".//f:participant", NS)
    assert participant.get("is_default_profile") == "true"
    used = {t.text for t in participant.iterfind(".//f:userTransports/f:transport_id", NS)}
    descriptors = list(root.iterfind(".//f:transport_descriptor", NS))
    assert used == {t.findtext("f:transport_id", namespaces=NS) for t in descriptors}
    assert "UDPv4" in {t.findtext("f:type", namespaces=NS) for t in descriptors}  # other hosts


def test_it_is_set_for_fast_dds_and_kept_out_of_a_users_choice() -> None:
    env: dict[str, str] = {}
    assert use_large_image_profile(env) == PROFILE
    assert all(env[v] == str(PROFILE) for v in PROFILE_VARIABLES)
    mine = {"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/my_profile.xml"}
    assert str(use_large_image_profile(mine)) == "/etc/my_profile.xml"
    assert mine == {"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/my_profile.xml"}
    other = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    assert use_large_image_profile(other) is None and set(other) == {"RMW_IMPLEMENTATION"}
