"""Minimising F: the paper's finite-difference AdaGrad and the solvers beyond it.

One solver a file behind one interface (:mod:`._base`), one entry point, :func:`minimise_loss`.
"""

from kfjax.optimise._base import TERMINATION as TERMINATION
from kfjax.optimise._base import AbstractSolver as AbstractSolver
from kfjax.optimise._base import OptimiseResult as OptimiseResult
from kfjax.optimise._base import run_solver as run_solver
from kfjax.optimise._minimise import METHODS as METHODS
from kfjax.optimise._minimise import calibrated_x as calibrated_x
from kfjax.optimise._minimise import jacobian_diagnostics as jacobian_diagnostics
from kfjax.optimise._minimise import make_solver as make_solver
from kfjax.optimise._minimise import minimise_loss as minimise_loss
from kfjax.optimise._problem import Problem as Problem
from kfjax.optimise._problem import problem_for as problem_for
from kfjax.optimise.adagrad import AdaGrad as AdaGrad
from kfjax.optimise.adagrad_fd import AdaGradFD as AdaGradFD
from kfjax.optimise.bfgs import BFGS as BFGS
from kfjax.optimise.gauss_newton import GaussNewton as GaussNewton
from kfjax.optimise.gd import GradientDescent as GradientDescent
from kfjax.optimise.levenberg_marquardt import LevenbergMarquardt as LevenbergMarquardt
from kfjax.optimise.line_search import SteepestDescentLineSearch as SteepestDescentLineSearch
from kfjax.optimise.map import map_problem as map_problem
