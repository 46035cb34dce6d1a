"""acpl: Affordance-Centric Policy Learning.

State and action are expressed in an oriented affordance frame so that a small
state-based diffusion policy learnt from ~10 demonstrations generalises across
object placements. Data flows one way:
recording (world frame) -> task frame -> policy -> action in frame -> world target -> robot.
"""

__version__ = "0.1.0"
