"""fo-envs: Gymnasium robot-control environments from published papers.

``import fo_envs`` registers every environment id (``fo_envs/...``).
"""

from fo_envs.registry import ENVS, register_all

__version__ = "0.1.0"
__all__ = ["ENVS", "__version__"]

register_all()
