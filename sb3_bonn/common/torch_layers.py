"""Features extractors for the parts of an observation, in SB3's convention (``BaseFeaturesExtractor``)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import is_image_space, preprocess_obs
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn


class SmallCNN(BaseFeaturesExtractor):
    """
    A CNN for small images (from 5 x 5 pixels), where SB3's ``NatureCNN`` needs at least 36 x 36:
    two 3 x 3 convolutions of stride 1 with ReLUs, then a linear layer and a ReLU, as
    ``NatureCNN`` ends. It takes channels-first images (``C x H x W``), as SB3's
    ``VecTransposeImage`` makes them.

    :param observation_space: a ``Box`` image space, ``C x H x W``.
    :param features_dim: the number of features (the last layer's units).
    :param n_channels: the channels of the two convolutions.
    :param normalized_image: the images are already floats in [0, 1]: only the ``Box`` and its
        three dimensions are checked, not its ``uint8`` dtype and 0-255 bounds (as ``NatureCNN``).
    :raises ValueError: for a space that is not such an image.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        features_dim: int = 32,
        n_channels: int = 16,
        normalized_image: bool = False,
    ) -> None:
        if not is_image_space(observation_space, check_channels=False, normalized_image=normalized_image):
            raise ValueError(
                f"SmallCNN takes images, a Box of shape (C, H, W) in uint8 from 0 to 255 (or normalized_image=True), "
                f"not {observation_space}"
            )
        assert isinstance(observation_space, spaces.Box)
        if min(observation_space.shape[1:]) < 5:
            raise ValueError(f"SmallCNN's two 3 x 3 convolutions need images of at least 5 x 5, got {observation_space.shape}")
        super().__init__(observation_space, features_dim)
        self.cnn = nn.Sequential(
            nn.Conv2d(observation_space.shape[0], n_channels, kernel_size=3),
            nn.ReLU(),
            nn.Conv2d(n_channels, n_channels, kernel_size=3),
            nn.ReLU(),
            nn.Flatten(),
        )
        with th.no_grad():
            n_flatten = self.cnn(th.as_tensor(observation_space.sample()[None]).float()).shape[1]
        self.linear = nn.Sequential(nn.Linear(n_flatten, features_dim), nn.ReLU())

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return self.linear(self.cnn(observations))


def _batch_of_one(space: spaces.Space) -> th.Tensor | dict[str, th.Tensor]:
    """A sample of ``space`` as a batch of one, as the policy passes observations."""
    if isinstance(space, spaces.Dict):
        return {key: th.as_tensor(np.asarray(value)[None]) for key, value in space.sample().items()}
    return th.as_tensor(np.asarray(space.sample())[None])


def make_extractor(
    extractor_class: Any,
    extractor_kwargs: dict[str, Any] | None,
    space: spaces.Space,
    part: str,
    normalize_images: bool = True,
) -> BaseFeaturesExtractor:
    """
    ``extractor_class(space, **extractor_kwargs)``, tried on a sample of ``space`` as the policy
    will call it (SB3's preprocessing first), so that an extractor that cannot take the space is
    refused when the policy is built, before any training.

    :param extractor_class: a ``BaseFeaturesExtractor`` subclass.
    :param extractor_kwargs: its keyword arguments.
    :param space: the space of the part it extracts from.
    :param part: what the part is, for the error messages (``"y"``, ``"the observation"``).
    :param normalize_images: SB3's ``normalize_images``: images are divided by 255 first.
    :raises TypeError: for a class that is not a features extractor.
    :raises ValueError: for an extractor that cannot take ``space``.
    """
    if not (isinstance(extractor_class, type) and issubclass(extractor_class, BaseFeaturesExtractor)):
        raise TypeError(
            f"the extractor of {part} must be a subclass of stable_baselines3's BaseFeaturesExtractor, got {extractor_class!r}"
        )
    name = extractor_class.__name__
    try:
        extractor = extractor_class(space, **(extractor_kwargs or {}))
        sample = _batch_of_one(space)
        with th.no_grad():
            out = extractor(preprocess_obs(sample, space, normalize_images=normalize_images))
    except (AssertionError, ValueError, TypeError, RuntimeError) as error:
        raise ValueError(f"{name} cannot take {part}, whose space is {space}: {error}") from None
    if tuple(out.shape) != (1, extractor.features_dim):
        raise ValueError(
            f"{name} on {part} ({space}) gives features of shape {tuple(out.shape[1:])} for one sample, "
            f"where its features_dim says ({extractor.features_dim},)"
        )
    return extractor
