"""Hand design optimisation: ``deltahands design`` (docs/design.md).

``space`` reads the YAML design space and encodes a design in a fixed set of parameters;
``objectives`` computes a design's objectives with the code of ``deltahands grasp``,
``deltahands workspace`` and ``deltahands characterize``; ``study`` runs the Optuna study
(storage, workers); ``report`` writes the front; ``recheck`` re-evaluates the answer to
"does a design dominate the paper's hands?" with more samples; ``suite`` writes the best
designs as a benchmark suite.
"""

from .objectives import OBJECTIVES, dominates
from .space import Space, load_space

__all__ = ["OBJECTIVES", "Space", "dominates", "load_space"]
