"""Detector evaluation: VOC mAP, confusion matrix with an Undetected column, video protocol."""
