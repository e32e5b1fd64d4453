from sb3_bonn.bonn.bonn import BONN
from sb3_bonn.bonn.policies import BonnPolicy, DiscreteBonnPolicy

__all__ = ["BONN", "BonnPolicy", "DiscreteBonnPolicy"]
