from sb3_bonn.rpg.policies import GruPolicy
from sb3_bonn.rpg.rpg import RPG

__all__ = ["RPG", "GruPolicy"]
