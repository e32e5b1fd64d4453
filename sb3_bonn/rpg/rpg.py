"""R-PG: the recurrent policy-gradient baseline of the paper (Section 3.2)."""

from __future__ import annotations

from typing import ClassVar

from sb3_bonn.common.episodic import EpisodicPolicyGradient
from sb3_bonn.common.policies import EpisodicRecurrentPolicy
from sb3_bonn.rpg.policies import GruPolicy


class RPG(EpisodicPolicyGradient):
    """
    Recurrent policy gradient (Wierstra et al., 2010; Section 3.2 of the paper): the episode-batch
    REINFORCE of :class:`~sb3_bonn.common.episodic.EpisodicPolicyGradient` with a GRU over the
    full observation at every step. It is the reference BONN is compared to: the same update,
    the whole observation always, no acquisition cost.

    :param policy: ``"GruPolicy"`` or a policy class.
    :param env: an environment id, an environment or a ``VecEnv``.
    :param kwargs: the keywords of :class:`~sb3_bonn.common.episodic.EpisodicPolicyGradient`
        (``learning_rate``, ``n_episodes``, ``gamma``, ``baseline``, ``policy_kwargs``, ...).
    """

    policy: GruPolicy  # type: ignore[assignment]
    policy_aliases: ClassVar[dict[str, type[EpisodicRecurrentPolicy]]] = {"GruPolicy": GruPolicy}  # type: ignore[assignment]
