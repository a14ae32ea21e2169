"""The robot contract's ROS encoding: message conversion (``codec``), QoS profiles
(``qos``), /diagnostics (``diagnostics``), /petcat/entities (``entities``) and checked
subscriptions (``subscriptions``). Everything here needs rclpy and the ROS 2 common
interfaces; the plain contract in ``petcat_msgs_py`` does not."""
