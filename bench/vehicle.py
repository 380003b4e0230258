"""The vehicle model: what the planner must respect about the AUV.

Kept as its own pluggable object so that kinematics (turn radius, Owen state space) can arrive
later without changing the planner contract.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Vehicle:
    """An AUV as a sphere of `safety_radius` with attitude limits (Table 1: +-22 degrees)."""

    safety_radius: float = 100.0  # metres; every collision query is for this sphere
    max_pitch_deg: float = 22.0  # |theta| bound; also sets the lattice window in z
    max_yaw_deg: float = 22.0  # |psi| bound; also sets the lattice window in y
    speed: float = 1.5  # m/s through still water, for travel-time costs

    def to_dict(self) -> dict[str, float]:
        return asdict(self)
