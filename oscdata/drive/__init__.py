"""Drive signals: the walking cubed sine (Eq. 6–8), the reaching rotation (Eq. 9), drive analysis."""

from __future__ import annotations

from .analysis import DriveAnalysis, analyse_drive, phase_lag_deg
from .reaching import reaching_drive
from .walking import WalkingDrive, walking_drive

__all__ = ["DriveAnalysis", "WalkingDrive", "analyse_drive", "phase_lag_deg", "reaching_drive", "walking_drive"]
