# One object seen by both cameras, matched and ranged by triangulation (thesis section 4.4.6).
#
# The two cameras sit a fixed baseline apart. Each camera's ray to the object makes an angle
# with the baseline (thesis theta_1, theta_2, from the cameras' tilt sensors). The left and
# right boxes are matched when they show the same area of the object: same class and an
# intersection over union (Jaccard index, thesis equation 4.19) above a threshold.

uint16 class_id        # class shared by both detections (dimensionless)
string label           # class name from the label map

Detection left         # the detection in the left image (normalized box, see Detection.msg)
Detection right        # the detection in the right image (normalized box, see Detection.msg)
float32 iou            # intersection over union of the left and right boxes, in [0, 1]

float64 left_angle_rad    # angle between the baseline and the left camera's ray, radians
float64 right_angle_rad   # angle between the baseline and the right camera's ray, radians
float64 range_m           # distance from the baseline's mid-point to the object, metres (S, eq 4.18)
float64 range_sigma_m     # one standard deviation of range_m, metres
float64 perpendicular_distance_m   # distance from the object to the baseline line, metres (H)
