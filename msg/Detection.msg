# One object found in one camera image by the DragNet SSD detector (thesis section 4.4).
#
# The box is axis-aligned, in normalized image coordinates: x = pixel column / image width,
# y = pixel row / image height, origin at the top-left corner of the image, x to the right,
# y down, both in [0, 1]. Multiply by the image's width and height to get pixels.

uint16 class_id   # index of the class in the detector's label map (dimensionless)
string label      # class name from the label map, e.g. "bucket"
float32 score     # detector confidence for class_id, in [0, 1] (dimensionless)

float32 xmin      # left edge of the box, normalized x in [0, 1]
float32 ymin      # top edge of the box, normalized y in [0, 1]
float32 xmax      # right edge of the box, normalized x in [0, 1], xmax >= xmin
float32 ymax      # bottom edge of the box, normalized y in [0, 1], ymax >= ymin
