"""DragNet: the MobileNetV1-SSD detector of thesis chapter 4, in small pieces.

Layers, each importing only those before it: ``classes`` (label map) -> ``boxes`` (box ops)
-> ``anchors`` -> ``box_coding`` -> ``matching`` -> ``losses`` -> ``backbone`` / ``heads``
-> ``model`` (wires them by injection) -> ``postprocess``. Everything but ``classes`` needs
torch; importing this package does not import torch.
"""
