"""cvq: Continuous Valued Q-learning (Takahashi, Takeda and Asada, 1999)."""
from cvq import _core
__version__ = _core.__version__
