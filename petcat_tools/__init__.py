"""Measurement and test tooling for a running graph, apart from the launch code in
``bringup``: domain isolation and resource sampling (``measure``), fault scenarios
(``faults``), the message fuzzer (``fuzz``) and the rollout report of a recording
(``rollout_report``)."""
