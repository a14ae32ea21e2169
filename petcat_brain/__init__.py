"""Tier 3 of the paper: mood, behavioural-mode attractor, brain policy, rewards and the node.

Everything except ``petcat_brain.node`` is plain Python (no rclpy), so the gym env, the
evaluation scripts and the node run one implementation of mood, attractor and masks.
"""
