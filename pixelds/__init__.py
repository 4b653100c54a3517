"""pixelds: pixel-wise pick/place robot learning from demonstrations.

``pixelds.make("block_stacking")`` gives a Gymnasium environment; importing the package also registers
the ids ``pixelds/BlockStacking-v0`` ... ``pixelds/HouseBuilding4-v0`` for ``gymnasium.make``;
``pixelds.load_policy(RUN_OR_HUB_ID)`` gives a trained policy that acts in it.
"""

from pixelds.env.registration import ENV_IDS, make, register_envs

__version__ = "0.2.0.dev0"
__all__ = ["ENV_IDS", "__version__", "load_policy", "make"]


def load_policy(source, device="cpu", revision=None):
    """A trained policy from a run folder, a checkpoint, a network folder or a Hub model id
    (``namespace/name``): ``policy.make_env()``, ``policy.act(obs)``; see :mod:`pixelds.policies`."""
    from pixelds.policies.loading import load_policy as load

    return load(source, device=device, revision=revision)


register_envs()
