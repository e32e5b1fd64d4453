from sb3_bonn.bonn.bonn import BONN
from sb3_bonn.bonn.policies import BonnPolicy

__all__ = ["BONN", "BonnPolicy"]
