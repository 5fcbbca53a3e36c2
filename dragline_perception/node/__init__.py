"""ROS 2 nodes of the package. Import a node module explicitly; this package imports none."""
