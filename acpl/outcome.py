"""How an episode ends: success, or a failure in one of the paper's three classes
(Section 6: joint limit, out of distribution, tracking error) with the reason behind it.

Both are string enums, so a results file holds plain strings (``"out_of_distribution"``,
``"timed_out"``) and a member compares equal to its string.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class FailureClass(StrEnum):
    """The paper's failure classes."""

    JOINT_LIMIT = "joint_limit"
    OUT_OF_DISTRIBUTION = "out_of_distribution"
    TRACKING_ERROR = "tracking_error"


class Reason(StrEnum):
    """What ended a failed episode; each reason belongs to one :class:`FailureClass`."""

    JOINT_LIMIT = "joint_limit"  # a joint reached its limit (or its IK target left the workspace)
    TIPPED = "tipped"  # an object fell over or off the table
    DROPPED = "dropped"  # a held object left the fingers
    SPILT = "spilt"  # the spoon tilted past its spill angle
    TIMED_OUT = "timed_out"  # the time limit passed without success
    UNFINISHED = "unfinished"  # a chained sub-policy handed over before its sub-task was done
    NO_HAND_OVER = "no_hand_over"  # a chained sub-task was done, but its progress never called it done in time
    TRACKING_LOST = "tracking_lost"  # the affordance was not seen for too long

    @property
    def failure_class(self) -> FailureClass:
        if self is Reason.JOINT_LIMIT:
            return FailureClass.JOINT_LIMIT
        if self is Reason.TRACKING_LOST:
            return FailureClass.TRACKING_ERROR
        return FailureClass.OUT_OF_DISTRIBUTION


FAILURE_CLASSES: tuple[str, ...] = tuple(c.value for c in FailureClass)  # plain strings: keys of results
REASONS: tuple[str, ...] = tuple(r.value for r in Reason)


@dataclass(frozen=True)
class Outcome:
    """``failure`` and ``reason`` are None on success (and while an episode runs)."""

    success: bool
    failure: FailureClass | None
    steps: int
    reason: Reason | None = None

    @classmethod
    def running(cls, steps: int) -> "Outcome":
        return cls(False, None, steps)

    @classmethod
    def succeeded(cls, steps: int) -> "Outcome":
        return cls(True, None, steps)

    @classmethod
    def failed(cls, reason: Reason, steps: int) -> "Outcome":
        return cls(False, reason.failure_class, steps, reason)
