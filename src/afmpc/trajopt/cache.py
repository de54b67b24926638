"""Built NLPs kept for reuse: a sweep meets the same gait layouts again and again.

The cache lives in memory. Since the derivatives are assembled block by block
(:mod:`afmpc.trajopt.blocks`) a build takes about 0.2 s, a third of a solve, so nothing is kept
on disk. (With the whole-graph SX derivatives a build took 1.4-2.1 s idle; the built solver
serialised to 121 MB that ``casadi.Function.load`` read back in 7.9 s, slower than building.
With the block derivatives, 6 stones, 2026-12-22: 11.7 MB per layout, loaded in 0.12 s against
a 0.17 s build, and 0.40-0.50 s against 0.54-0.62 s interleaved under load: the same plan, bit
for bit, for a few hundredths of a second per cold ``afmpc plan``; not kept.)
"""

from __future__ import annotations

from afmpc.model import RobotModel
from afmpc.trajopt.nlp import TrajOptProblem
from afmpc.trajopt.options import GaitLayout, TrajOptOptions


class ProblemCache:
    """The robot model and the problems built on it, keyed by (layout, options).

    A problem depends on the course only through bounds and parameters, so every course with the
    same gait layout reuses one. ``model`` None: the packaged robot, loaded on first use.
    """

    def __init__(self, model: RobotModel | None = None) -> None:
        self._model = model
        self._problems: dict[tuple[GaitLayout, TrajOptOptions], TrajOptProblem] = {}

    @property
    def model(self) -> RobotModel:
        if self._model is None:
            self._model = RobotModel()
        return self._model

    def problem(self, layout: GaitLayout, options: TrajOptOptions) -> TrajOptProblem:
        """The NLP for ``layout`` and ``options``, built on first use."""
        key = (layout, options)
        if key not in self._problems:
            self._problems[key] = TrajOptProblem(layout, options, self.model)
        return self._problems[key]

    def __len__(self) -> int:
        return len(self._problems)

    def clear(self) -> None:
        """Forget the built problems (the model stays)."""
        self._problems.clear()


#: The cache :func:`afmpc.trajopt.plan_trajectory` uses when given none.
DEFAULT_CACHE = ProblemCache()
