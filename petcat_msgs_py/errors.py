"""Errors raised by contract decoding and validation.

Every message says what was wrong and how to fix it. Nodes catch ``ContractError`` (the
base class), log it as a warning, count it on /diagnostics and keep running.
"""

from __future__ import annotations


class ContractError(ValueError):
    """A message or value that breaks the robot contract (docs/contract.md)."""

    #: short machine-readable reason used as a /diagnostics counter key
    reason = "invalid"


class SizeError(ContractError):
    reason = "wrong_size"


class NonFiniteError(ContractError):
    reason = "non_finite"


class JointNameError(ContractError):
    reason = "joint_names"


class RangeError(ContractError):
    reason = "out_of_range"


class LayoutError(ContractError):
    reason = "bad_layout"


class UnknownIdError(ContractError):
    reason = "unknown_id"


class FrameError(ContractError):
    reason = "wrong_frame"
