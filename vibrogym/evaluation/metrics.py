"""The episode metrics under their former name: :mod:`vibrogym.scoring.metrics`.

The metrics moved to :mod:`vibrogym.scoring` (issue 32) because the agents' training and
checks score with them and the agents sit below ``evaluation``. This name stays so that
code outside the package that imports ``vibrogym.evaluation.metrics`` keeps working; the
package itself imports :mod:`vibrogym.scoring.metrics`. Every public name is the same
object (``tests/test_metrics.py`` checks it).
"""

from vibrogym.scoring.metrics import *  # noqa: F403  (the public names, __all__)
from vibrogym.scoring.metrics import __all__  # noqa: F401
