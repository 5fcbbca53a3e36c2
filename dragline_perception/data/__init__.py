"""Labelled images for DragNet: annotations, file formats, synthetic scenes, augmentation."""
