"""dragline_perception: onboard stereo perception for walking draglines (thesis chapter 4).

Importing this package stays light: it pulls in neither ``rclpy`` nor ``torch``. The ROS 2 node
lives in :mod:`dragline_perception.node.detector`, the ``dragline`` command in
:mod:`dragline_perception.cli`, and the result message definitions in
:mod:`dragline_perception.interfaces`.
"""

__all__: list[str] = []
