"""Training DragNet (thesis 4.4.8, Table 4.3): batches, the RMSProp loop, checkpoints, logs."""
