"""pixelds: pixel-wise pick/place robot learning from demonstrations.

``pixelds.make("block_stacking")`` gives a Gymnasium environment; importing the package also registers
the ids ``pixelds/BlockStacking-v0`` ... ``pixelds/HouseBuilding4-v0`` for ``gymnasium.make``.
"""

from pixelds.env.registration import ENV_IDS, make, register_envs

__version__ = "0.1.0"
__all__ = ["ENV_IDS", "__version__", "make"]

register_envs()
