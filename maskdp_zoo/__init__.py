"""maskdp-zoo: MaskDP policies, Gymnasium goal/prompt envs over dm-control, and a model zoo.

Importing this package registers the `maskdp/...` Gymnasium ids (via the `envs` package).
"""
import envs  # noqa: F401  (registers the environments)
from maskdp_zoo.data import TrajectoryDataset, collect, read_episodes, write_episode

__version__ = "0.1.0"
__all__ = ["collect", "TrajectoryDataset", "read_episodes", "write_episode", "__version__"]
