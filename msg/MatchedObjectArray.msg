# All objects matched between one left image and one right image.

std_msgs/Header header     # stamp: capture time of the image pair; frame_id: the stereo rig's frame
MatchedObject[] objects    # may be empty: nothing matched in this pair
