"""The paper's environments, installed as ``sb3_bonn_envs`` and registered with gymnasium on import."""
