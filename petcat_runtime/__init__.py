"""What every node and script runs on, apart from the contract: parameter tables
(``params``), realtime scheduling (``realtime``), the model manifest (``manifest``), log lines
(``log``), the local DDS transport (``transport``) and, with rclpy, the node runner
(``ros_node``) and parameter declaration (``ros_params``)."""
