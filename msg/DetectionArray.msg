# All detections in one image of one camera.

std_msgs/Header header   # stamp: capture time of the image; frame_id: that camera's frame
string camera            # which camera of the stereo pair: "left" or "right"
Detection[] detections   # may be empty: an image with nothing detected
